"""Beam configuration: YAML parsing and validation into frozen dataclasses.

All values are SI; every key carries its unit (``length_m``, ``youngs_modulus_pa``, ...).
Numbers may be written as YAML numbers or as numeric strings: PyYAML (YAML 1.1) reads
``197e9`` (no dot) as a string, so such strings are accepted when ``float()`` parses them to a
finite value. Booleans, non-finite and other non-numeric values are rejected.

Every error is a ``ValueError`` (``FileNotFoundError`` for a missing file) with a one-line
message that starts with the file name and names the field, e.g.
``beam.yaml: facing.thickness_m must be > 0, got -1``. Unknown keys are errors too (a
misspelt ``widht_m`` would otherwise be ignored silently); the ``calibration`` block written by
``shearpiezo model calibrate`` is a record and is not read.
"""
import dataclasses
import difflib
import hashlib
import math
import pathlib

import yaml

# The keys of every mapping, by dotted path ('' is the document). Reading a key not listed here
# is a programming error; a key in the file not listed here is the user's (see _Reader.keys).
KEYS = {
    '': ('beam', 'facing', 'core', 'piezo', 'stack', 'damping', 'charge_amplifier', 'mesh',
         'calibration'),
    'beam': ('length_m', 'width_m'),
    'facing': ('thickness_m', 'youngs_modulus_pa', 'density_kg_m3'),
    'core': ('thickness_m', 'foam', 'spacers'),
    'core.foam': ('shear_modulus_pa', 'density_kg_m3'),
    'core.spacers': ('shear_modulus_pa', 'density_kg_m3', 'length_m', 'centres_m'),
    'piezo': ('length_m', 'width_m', 'thickness_m', 'compliance_s55_m2_per_n', 'd15_m_per_v',
              'permittivity_f_per_m', 'density_kg_m3', 'actuator_centre_m', 'gap_m'),
    'stack': ('alumina', 'glue', 'actuator_glue_stiffness_factor',
              'sensor_glue_stiffness_factor'),
    'stack.alumina': ('thickness_m', 'shear_modulus_pa', 'density_kg_m3', 'layers'),
    'stack.glue': ('thickness_m', 'shear_modulus_pa', 'density_kg_m3', 'layers'),
    'damping': ('modal_damping_ratios', 'structural_loss_factor'),
    'charge_amplifier': ('feedback_capacitance_f', 'feedback_resistance_ohm'),
    'mesh': ('elements_per_m', 'min_elements_per_segment'),
}
# Dense FE matrices have 6 DOFs per element: 2000 elements are 12k DOFs, 1.1 GB per matrix.
MAX_ELEMENTS = 2000


@dataclasses.dataclass(frozen=True)
class Facing:
    """One stainless-steel facing (both facings are equal)."""

    thickness_m: float
    youngs_modulus_pa: float
    density_kg_m3: float


@dataclasses.dataclass(frozen=True)
class CoreMaterial:
    """A core material working in transverse shear (foam tape or foam spacer)."""

    shear_modulus_pa: float
    density_kg_m3: float


@dataclasses.dataclass(frozen=True)
class Spacers:
    """Foam spacers in the core near the clamp."""

    material: CoreMaterial
    length_m: float
    centres_m: tuple


@dataclasses.dataclass(frozen=True)
class Piezo:
    """Shear piezo patch data (actuator and sensor are identical) and their placement."""

    length_m: float
    width_m: float
    thickness_m: float
    compliance_s55_m2_per_n: float
    d15_m_per_v: float
    permittivity_f_per_m: float
    density_kg_m3: float
    actuator_centre_m: float
    gap_m: float


@dataclasses.dataclass(frozen=True)
class Layer:
    """A passive layer in series with each piezo (alumina or glue), ``layers`` of them."""

    thickness_m: float
    shear_modulus_pa: float
    density_kg_m3: float
    layers: int


@dataclasses.dataclass(frozen=True)
class Stack:
    """Series layers of each transducer stack; glue stiffness factors per region."""

    alumina: Layer
    glue: Layer
    actuator_glue_stiffness_factor: float
    sensor_glue_stiffness_factor: float


@dataclasses.dataclass(frozen=True)
class Damping:
    """Modal damping. ``kind`` is 'modal_damping_ratios' or 'structural_loss_factor'."""

    kind: str
    values: tuple

    def ratios(self, n_modes):
        """Damping ratio of modes 1..n_modes, shape (n_modes,).

        Modes beyond the list take its last entry; a loss factor eta gives zeta = eta/2.
        """
        vals = self.values if self.kind == 'modal_damping_ratios' else (self.values[0] / 2,)
        out = [vals[min(i, len(vals) - 1)] for i in range(n_modes)]
        return tuple(float(v) for v in out)


@dataclasses.dataclass(frozen=True)
class ChargeAmplifier:
    """Inverting charge amplifier on the sensor: V_s/Q = -R_f s / (R_f C_f s + 1)."""

    feedback_capacitance_f: float
    feedback_resistance_ohm: float


@dataclasses.dataclass(frozen=True)
class Mesh:
    """Mesh density: elements per metre, at least ``min_elements_per_segment`` per segment."""

    elements_per_m: float
    min_elements_per_segment: int


@dataclasses.dataclass(frozen=True)
class BeamConfig:
    """The whole beam model configuration (see config/beam.yaml for the meaning of keys)."""

    length_m: float
    width_m: float
    facing: Facing
    core_thickness_m: float
    foam: CoreMaterial
    spacers: Spacers
    piezo: Piezo
    stack: Stack
    damping: Damping
    charge_amplifier: ChargeAmplifier
    mesh: Mesh
    source_text: str = ''
    source_name: str = 'config'

    @property
    def source_sha256(self):
        """sha256 hex digest of the YAML text this config was parsed from."""
        return hashlib.sha256(self.source_text.encode()).hexdigest()


class _Reader:
    """Reads typed fields from nested dicts, raising errors that name file and field."""

    def __init__(self, name):
        self.name = name

    def fail(self, field, msg):
        raise ValueError(f'{self.name}: {field} {msg}')

    def section(self, data, field):
        """The mapping at ``field``, its keys checked against :data:`KEYS`."""
        value = self._get(data, field)
        if not isinstance(value, dict):
            self.fail(field, f'must be a mapping, got {_short(value)}')
        self.keys(value, field)
        return value

    def keys(self, data, field):
        """Reject keys of the mapping ``data`` (at dotted ``field``) that KEYS does not list."""
        known = KEYS[field]
        for key in data:
            if key not in known:
                close = difflib.get_close_matches(str(key), known, n=1)
                hint = f'did you mean {close[0]}?' if close else f'known: {", ".join(known)}'
                name = str(key) if str(key).isprintable() else repr(key)  # one line
                self.fail(f'{field}.{name}' if field else name, f'is not a known key ({hint})')

    def number(self, data, field, lo=None, lo_open=True, hi=None, hi_open=True):
        value = self._to_float(field, self._get(data, field))
        self._check_range(field, value, lo, lo_open, hi, hi_open)
        return value

    def integer(self, data, field, lo):
        value = self._get(data, field)
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(field, f'must be an integer, got {_short(value)}')
        if value < lo:
            self.fail(field, f'must be >= {lo}, got {value}')
        return value

    def numbers(self, data, field, lo=None, lo_open=True, hi=None, hi_open=True, min_len=1):
        values = self._get(data, field)
        if not isinstance(values, list) or len(values) < min_len:
            self.fail(field, f'must be a list of at least {min_len} numbers, got '
                      f'{_short(values)}')
        out = []
        for i, v in enumerate(values):
            item = f'{field}[{i}]'
            out.append(self._to_float(item, v))
            self._check_range(item, out[-1], lo, lo_open, hi, hi_open)
        return tuple(out)

    def _get(self, data, field):
        section, _, key = field.rpartition('.')
        assert key in KEYS[section], field  # every field read is declared in KEYS
        if key not in data:
            self.fail(field, 'is missing')
        return data[key]

    def _to_float(self, field, value):
        if isinstance(value, bool) or not isinstance(value, (int, float, str)):
            self.fail(field, f'must be a number, got {_short(value)}')
        try:
            out = float(value)
        except (ValueError, OverflowError):   # 'abc'; an int beyond the float range
            self.fail(field, f'must be a number, got {_short(value)}')
        if not math.isfinite(out):
            self.fail(field, f'must be finite, got {_short(value)}')
        return out

    def _check_range(self, field, v, lo, lo_open, hi, hi_open):
        if lo is not None and (v <= lo if lo_open else v < lo):
            self.fail(field, f"must be {'>' if lo_open else '>='} {lo:g}, got {v:g}")
        if hi is not None and (v >= hi if hi_open else v > hi):
            self.fail(field, f"must be {'<' if hi_open else '<='} {hi:g}, got {v:g}")


def _core_material(r, data, prefix):
    return CoreMaterial(
        shear_modulus_pa=r.number(data, f'{prefix}.shear_modulus_pa', lo=0, lo_open=False),
        density_kg_m3=r.number(data, f'{prefix}.density_kg_m3', lo=0, lo_open=False))


def _layer(r, data, prefix):
    return Layer(thickness_m=r.number(data, f'{prefix}.thickness_m', lo=0, lo_open=False),
                 shear_modulus_pa=r.number(data, f'{prefix}.shear_modulus_pa', lo=0),
                 density_kg_m3=r.number(data, f'{prefix}.density_kg_m3', lo=0, lo_open=False),
                 layers=r.integer(data, f'{prefix}.layers', lo=0))


def _piezo(r, data):
    pos = dict(lo=0)
    p = Piezo(length_m=r.number(data, 'piezo.length_m', **pos),
              width_m=r.number(data, 'piezo.width_m', **pos),
              thickness_m=r.number(data, 'piezo.thickness_m', **pos),
              compliance_s55_m2_per_n=r.number(data, 'piezo.compliance_s55_m2_per_n', **pos),
              d15_m_per_v=r.number(data, 'piezo.d15_m_per_v'),
              permittivity_f_per_m=r.number(data, 'piezo.permittivity_f_per_m', **pos),
              density_kg_m3=r.number(data, 'piezo.density_kg_m3', lo=0, lo_open=False),
              actuator_centre_m=r.number(data, 'piezo.actuator_centre_m', **pos),
              gap_m=r.number(data, 'piezo.gap_m', **pos))
    k2 = p.d15_m_per_v ** 2 / (p.compliance_s55_m2_per_n * p.permittivity_f_per_m)
    if k2 >= 1:
        r.fail('piezo.d15_m_per_v', f'gives a coupling k15^2 = d^2/(s eps) = {k2:.3g} >= 1')
    return p


def _damping(r, data):
    keys = [k for k in ('modal_damping_ratios', 'structural_loss_factor') if k in data]
    if len(keys) != 1:
        r.fail('damping', 'must give exactly one of modal_damping_ratios, '
               f'structural_loss_factor; got {sorted(map(str, data)) or "neither"}')
    if keys[0] == 'modal_damping_ratios':
        values = r.numbers(data, 'damping.modal_damping_ratios', lo=0, lo_open=False, hi=1)
    else:
        values = (r.number(data, 'damping.structural_loss_factor', lo=0, lo_open=False, hi=2),)
    return Damping(kind=keys[0], values=values)


def from_dict(data, name='config', source_text=''):
    """Validate a parsed YAML mapping and return a :class:`BeamConfig`.

    Parameters
    ----------
    data : dict
        The parsed YAML document (layout of config/beam.yaml).
    name : str
        File name used as prefix of error messages.
    source_text : str
        The YAML text (kept for hashing and for the model file).

    Raises
    ------
    ValueError
        Naming the offending field and value.
    """
    r = _Reader(name)
    if not isinstance(data, dict):
        r.fail('document', f'must be a mapping, got {type(data).__name__}')
    r.keys(data, '')
    beam, facing, core = (r.section(data, k) for k in ('beam', 'facing', 'core'))
    spacers = r.section(core, 'core.spacers')
    stack = r.section(data, 'stack')
    ca, mesh = r.section(data, 'charge_amplifier'), r.section(data, 'mesh')
    cfg = BeamConfig(
        length_m=r.number(beam, 'beam.length_m', lo=0),
        width_m=r.number(beam, 'beam.width_m', lo=0),
        facing=Facing(thickness_m=r.number(facing, 'facing.thickness_m', lo=0),
                      youngs_modulus_pa=r.number(facing, 'facing.youngs_modulus_pa', lo=0),
                      density_kg_m3=r.number(facing, 'facing.density_kg_m3', lo=0)),
        core_thickness_m=r.number(core, 'core.thickness_m', lo=0),
        foam=_core_material(r, r.section(core, 'core.foam'), 'core.foam'),
        spacers=Spacers(material=_core_material(r, spacers, 'core.spacers'),
                        length_m=r.number(spacers, 'core.spacers.length_m', lo=0),
                        centres_m=r.numbers(spacers, 'core.spacers.centres_m', min_len=0)),
        piezo=_piezo(r, r.section(data, 'piezo')),
        stack=Stack(alumina=_layer(r, r.section(stack, 'stack.alumina'), 'stack.alumina'),
                    glue=_layer(r, r.section(stack, 'stack.glue'), 'stack.glue'),
                    actuator_glue_stiffness_factor=r.number(
                        stack, 'stack.actuator_glue_stiffness_factor', lo=0),
                    sensor_glue_stiffness_factor=r.number(
                        stack, 'stack.sensor_glue_stiffness_factor', lo=0)),
        damping=_damping(r, r.section(data, 'damping')),
        charge_amplifier=ChargeAmplifier(
            feedback_capacitance_f=r.number(ca, 'charge_amplifier.feedback_capacitance_f', lo=0),
            feedback_resistance_ohm=r.number(ca, 'charge_amplifier.feedback_resistance_ohm',
                                             lo=0)),
        mesh=Mesh(elements_per_m=r.number(mesh, 'mesh.elements_per_m', lo=0),
                  min_elements_per_segment=r.integer(mesh, 'mesh.min_elements_per_segment', 1)),
        source_text=source_text, source_name=name)
    _check_layout(r, cfg)
    return cfg


def _check_layout(r, cfg):
    """Reject spacers or patches that leave the beam or overlap each other, and meshes too
    large to assemble."""
    from .layout import n_elements, patch_spans, segments, spacer_spans  # layout uses our types
    spans = [(f'core.spacers.centres_m[{i}]', a, b) for i, (a, b) in enumerate(spacer_spans(cfg))]
    spans += [(f'piezo.actuator_centre_m ({name})', a, b)
              for name, (a, b) in patch_spans(cfg).items()]
    for field, a, b in spans:
        if a < 0 or b > cfg.length_m:
            r.fail(field, f'puts [{a:g}, {b:g}] m outside the beam [0, {cfg.length_m:g}] m')
    spans.sort(key=lambda s: s[1])
    for (f1, _, b1), (f2, a2, _) in zip(spans, spans[1:]):
        if a2 < b1:
            r.fail(f2, f'overlaps {f1}')
    total = sum(n_elements(cfg.mesh, seg.x1_m - seg.x0_m) for seg in segments(cfg))
    if total > MAX_ELEMENTS:
        r.fail('mesh', f'gives {total:.4g} elements, more than the {MAX_ELEMENTS} the dense FE '
               'matrices allow (lower elements_per_m or min_elements_per_segment)')


def load(path):
    """Read and validate a beam YAML file.

    Parameters
    ----------
    path : str or pathlib.Path

    Returns
    -------
    BeamConfig
    """
    path = pathlib.Path(path)
    return loads(read_text(path), name=path.name)


def read_text(path):
    """The text of a config file, or a one-line error naming the file.

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    ValueError
        If it is a directory, unreadable or not UTF-8 text.
    """
    path = pathlib.Path(path)
    if not path.exists():
        raise FileNotFoundError(f'{path}: no such config file')
    if path.is_dir():
        raise ValueError(f'{path}: is a directory, not a config file')
    try:
        return path.read_text(encoding='utf-8')
    except UnicodeDecodeError as exc:
        raise ValueError(f'{path}: not a UTF-8 text file (byte {exc.start})') from None
    except OSError as exc:
        raise ValueError(f'{path}: cannot read: {exc.strerror or exc}') from None


def parse(text, name='config'):
    """The YAML document in ``text``; a malformed one is a one-line ValueError with its place."""
    try:
        return yaml.safe_load(text)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        what = exc.problem or exc.context or 'malformed'
        raise ValueError(f'{name}: not valid YAML{where}: {what}') from None
    except yaml.YAMLError as exc:   # e.g. a control character (ReaderError)
        raise ValueError(f'{name}: not valid YAML: {" ".join(str(exc).split())}') from None


def loads(text, name='config'):
    """Parse and validate YAML text (see :func:`load`)."""
    return from_dict(parse(text, name), name=name, source_text=text)


def _short(value, limit=60):
    """One-line repr of a value from the file, cut to ``limit`` characters."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + '...'


def replace(cfg, **changes):
    """Copy of ``cfg`` with top-level fields replaced; a dict value updates that sub-dataclass.

    Example: ``replace(cfg, foam={'shear_modulus_pa': 1e6}, core_thickness_m=4e-4)``.
    The copy is not re-validated and keeps the source text of ``cfg`` (analysis use only).
    """
    out = {}
    for key, value in changes.items():
        part = getattr(cfg, key)
        out[key] = dataclasses.replace(part, **value) if isinstance(value, dict) else value
    return dataclasses.replace(cfg, **out)
