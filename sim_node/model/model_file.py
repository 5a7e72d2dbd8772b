"""The reduced-model file (``config/beam_model.npz``): save atomically, load with checks.

Contents (numpy ``.npz``, no pickles): the continuous state-space model
    x' = A x + B u,   y = C x + D u,
u = [base_acceleration (m/s^2), actuator_voltage (V)], y = [tip_displacement (m, relative to
the base), sensor_charge (C, sensor short-circuited)], x = [eta; eta'] the modal coordinates
of the retained modes (mass-normalised, sqrt(kg) m-equivalent). A, B, C is the modal part, D
the static residual of the dropped modes (``D_static``, stored under that name too, equal to
D), ``static_gain`` the exact full-model static gain. The charge amplifier is not in the model
(it is modelled downstream); its C_f and R_f are stored for reference and for H0.
"""
import dataclasses
import hashlib
import json
import pathlib

import numpy as np

from . import atomic

FORMAT_VERSION = 1
_ARRAYS = ('A', 'B', 'C', 'D', 'D_static', 'static_gain', 'frequencies_hz', 'damping_ratios')
_SCALARS = ('h0_v_per_v', 'mode1_share_of_h0', 'charge_amplifier_feedback_capacitance_f',
            'charge_amplifier_feedback_resistance_ohm')
_TEXTS = ('source_config', 'source_sha256', 'damping_source')


@dataclasses.dataclass(frozen=True, eq=False)
class ReducedModel:
    """Reduced sandwich-beam plant (see module docstring for the meaning of each matrix).

    Attributes
    ----------
    A : ndarray, shape (2N, 2N)
    B : ndarray, shape (2N, 2)
    C : ndarray, shape (2, 2N)
    D : ndarray, shape (2, 2)
        Static residual feedthrough [[m per m/s^2, m/V], [C per m/s^2, C/V]].
    D_static : ndarray, shape (2, 2)
        Same as D (the static correction, named).
    static_gain : ndarray, shape (2, 2)
        Full-model static gain (modal part at DC plus D).
    frequencies_hz, damping_ratios : ndarray, shape (N,)
    input_names, output_names : tuple of str
    units : dict of str to str
        Unit of every input and output name.
    h0_v_per_v : float
        Static H22 with the pass-band charge-amplifier gain -1/C_f (V/V).
    mode1_share_of_h0 : float
        Fraction of H0 carried by mode 1.
    charge_amplifier_feedback_capacitance_f, charge_amplifier_feedback_resistance_ohm : float
    source_config : str
        The YAML text the model was built from; ``source_sha256`` its sha256.
    damping_source : str
        'modal_damping_ratios' or 'structural_loss_factor'.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    D_static: np.ndarray
    static_gain: np.ndarray
    frequencies_hz: np.ndarray
    damping_ratios: np.ndarray
    input_names: tuple
    output_names: tuple
    units: dict
    h0_v_per_v: float
    mode1_share_of_h0: float
    charge_amplifier_feedback_capacitance_f: float
    charge_amplifier_feedback_resistance_ohm: float
    source_config: str
    source_sha256: str
    damping_source: str

    @property
    def n_modes(self):
        return len(self.frequencies_hz)

    def frequency_response(self, freqs_hz):
        """C (j w I - A)^-1 B + D, complex, shape (f, 2, 2) ([tip m; charge C] per input)."""
        out = []
        for f in np.asarray(freqs_hz, dtype=float):
            s = 2j * np.pi * f
            out.append(self.C @ np.linalg.solve(s * np.eye(len(self.A)) - self.A, self.B))
        return np.array(out) + self.D


def save_reduced_model(path, model):
    """Write ``model`` to ``path`` (.npz) atomically: a temporary file in the same directory is
    fully written and fsynced, then renamed over the target, so a failure never leaves a
    partial file."""
    payload = {k: np.asarray(getattr(model, k), dtype=np.float64) for k in _ARRAYS + _SCALARS}
    payload.update({k: np.array(getattr(model, k)) for k in _TEXTS})
    payload['names_json'] = np.array(json.dumps({'inputs': list(model.input_names),
                                                 'outputs': list(model.output_names),
                                                 'units': model.units}))
    payload['format_version'] = np.array(FORMAT_VERSION)
    atomic.write_atomic(path, lambda fh: np.savez(fh, **payload))


def load_reduced_model(path):
    """Read and check a reduced-model file; never unpickles (``allow_pickle=False``).

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    ValueError
        One line naming the file and the fault: a directory, empty, not an npz (zip) archive,
        truncated or corrupt, a missing field, a field of the wrong type or shape, non-finite
        values, inconsistent dimensions, or a source hash that does not match its config.
    """
    path = pathlib.Path(path)
    raw = _read_npz(path)
    missing = [k for k in _ARRAYS + _SCALARS + _TEXTS + ('names_json', 'format_version')
               if k not in raw]
    if missing:
        raise ValueError(f'{path}: missing field(s) {", ".join(missing)}')
    version = _scalar(path, raw, 'format_version')
    if version != FORMAT_VERSION:
        raise ValueError(f'{path}: format_version {version:g} unsupported '
                         f'(expected {FORMAT_VERSION})')
    model = ReducedModel(
        **{k: _array(path, raw, k) for k in _ARRAYS},
        **{k: _scalar(path, raw, k) for k in _SCALARS}, **{k: _text(path, raw, k) for k in _TEXTS},
        **_names(path, _text(path, raw, 'names_json')))
    _check(path, model)
    return model


_ZIP_MAGIC = b'PK\x03\x04'   # a local file header: every npz starts with one


def _read_npz(path):
    """All members of the npz at ``path`` as arrays, or a one-line error saying why not."""
    if not path.exists():
        raise FileNotFoundError(f'{path}: no such reduced-model file')
    if path.is_dir():
        raise ValueError(f'{path}: is a directory, not a reduced-model file')
    try:
        with open(path, 'rb') as fh:
            head = fh.read(len(_ZIP_MAGIC))
    except OSError as exc:
        raise ValueError(f'{path}: cannot read: {exc.strerror or exc}') from None
    if not head:
        raise ValueError(f'{path}: not a readable reduced-model file: the file is empty')
    if head != _ZIP_MAGIC:   # checked here: numpy would try it as a pickle and say so
        raise ValueError(f'{path}: not a readable reduced-model file: not an npz (zip) '
                         'archive')
    field = None
    try:
        with np.load(path, allow_pickle=False) as data:
            raw = {}
            for field in data.files:
                raw[field] = data[field]
            return raw
    except Exception as exc:   # noqa: BLE001 - damaged input: zipfile, zlib and numpy's header
        # parser raise an open set (BadZipFile, zlib.error, EOFError, RuntimeError for a set
        # 'encrypted' flag, tokenize.TokenError, ...); every one means "not a readable file".
        where = f'field {field!r}' if field else 'truncated or corrupt npz'
        message = f'{where} ({exc})' if str(exc) else f'{where} ({type(exc).__name__})'
        # One line: member names and zipfile's messages come from the file and may hold '\n'.
        raise ValueError(f'{path}: not a readable reduced-model file: '
                         f'{" ".join(message.split())}') from None


def _array(path, raw, key):
    value = raw[key]
    if value.dtype.kind not in 'iuf':
        raise ValueError(f'{path}: {key} must be a real numeric array, got dtype {value.dtype}')
    return value.astype(np.float64)


def _scalar(path, raw, key):
    value = _array(path, raw, key)
    if value.shape != ():
        raise ValueError(f'{path}: {key} must be a scalar, got shape {value.shape}')
    if not np.isfinite(value):
        raise ValueError(f'{path}: {key} is not finite ({value})')
    return float(value)


def _text(path, raw, key):
    value = raw[key]
    if value.dtype.kind != 'U' or value.shape != ():
        raise ValueError(f'{path}: {key} must be a text scalar, got dtype {value.dtype} '
                         f'shape {value.shape}')
    return str(value)


def _names(path, text):
    """input_names, output_names, units from the ``names_json`` field."""
    try:
        names = json.loads(text)
        inputs, outputs, units = names['inputs'], names['outputs'], names['units']
    except (ValueError, TypeError, KeyError):
        raise ValueError(f'{path}: names_json must be JSON with inputs, outputs and units') \
            from None
    texts = (isinstance(v, list) and len(v) == 2 and all(isinstance(x, str) for x in v)
             for v in (inputs, outputs))
    if not all(texts):
        raise ValueError(f'{path}: names_json needs 2 input and 2 output names (text)')
    if not isinstance(units, dict) or set(inputs + outputs) - set(units):
        raise ValueError(f'{path}: names_json units missing for some inputs/outputs')
    return {'input_names': tuple(inputs), 'output_names': tuple(outputs), 'units': dict(units)}


def _check(path, m):
    n = m.A.shape[0] if m.A.ndim == 2 else -1
    if n <= 0 or n % 2:
        raise ValueError(f'{path}: A must be square of even size 2N, got shape {m.A.shape}')
    shapes = {'A': (n, n), 'B': (n, 2), 'C': (2, n), 'D': (2, 2), 'D_static': (2, 2),
              'static_gain': (2, 2), 'frequencies_hz': (n // 2,), 'damping_ratios': (n // 2,)}
    for key, shape in shapes.items():
        arr = getattr(m, key)
        if arr.shape != shape:
            raise ValueError(f'{path}: {key} has shape {arr.shape}, expected {shape} '
                             f'(N = {n // 2} modes from A)')
        if not np.all(np.isfinite(arr)):
            raise ValueError(f'{path}: {key} contains non-finite values')
    if not np.all(m.frequencies_hz > 0):
        raise ValueError(f'{path}: frequencies_hz must be > 0, got {m.frequencies_hz}')
    if not np.all((m.damping_ratios >= 0) & (m.damping_ratios < 1)):
        raise ValueError(f'{path}: damping_ratios must be in [0, 1), got {m.damping_ratios}')
    expected = modal_a(2 * np.pi * m.frequencies_hz, m.damping_ratios)
    if not np.allclose(m.A, expected, rtol=1e-9, atol=0):
        raise ValueError(f'{path}: A is not the modal matrix of frequencies_hz and '
                         'damping_ratios')
    if not np.array_equal(m.D, m.D_static):
        raise ValueError(f'{path}: D and D_static differ')
    if m.charge_amplifier_feedback_capacitance_f <= 0 or \
            m.charge_amplifier_feedback_resistance_ohm <= 0:
        raise ValueError(f'{path}: charge-amplifier C_f and R_f must be > 0')
    if hashlib.sha256(m.source_config.encode()).hexdigest() != m.source_sha256:
        raise ValueError(f'{path}: source_sha256 does not match source_config')


def modal_a(omega_rad_s, damping_ratios):
    """State matrix [[0, I], [-diag(w^2), -diag(2 zeta w)]] of modal coordinates [eta; eta']."""
    n = len(omega_rad_s)
    zero, eye = np.zeros((n, n)), np.eye(n)
    return np.block([[zero, eye],
                     [-np.diag(omega_rad_s**2), -np.diag(2 * damping_ratios * omega_rad_s)]])
