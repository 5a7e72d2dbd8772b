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
import zipfile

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
    """Read and check a reduced-model file.

    Raises
    ------
    ValueError
        If the file is not a readable npz, misses a field, has inconsistent shapes,
        non-finite values, or a source hash that does not match its source config.
    """
    path = pathlib.Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            raw = {k: data[k] for k in data.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise ValueError(f'{path.name}: not a readable reduced-model file: {exc}') from exc
    missing = [k for k in _ARRAYS + _SCALARS + _TEXTS + ('names_json', 'format_version')
               if k not in raw]
    if missing:
        raise ValueError(f'{path.name}: missing field(s) {", ".join(missing)}')
    if int(raw['format_version']) != FORMAT_VERSION:
        raise ValueError(f'{path.name}: format_version {int(raw["format_version"])} '
                         f'unsupported (expected {FORMAT_VERSION})')
    names = json.loads(str(raw['names_json']))
    model = ReducedModel(
        **{k: np.asarray(raw[k], dtype=np.float64) for k in _ARRAYS},
        **{k: float(raw[k]) for k in _SCALARS}, **{k: str(raw[k]) for k in _TEXTS},
        input_names=tuple(names['inputs']), output_names=tuple(names['outputs']),
        units=dict(names['units']))
    _check(path.name, model)
    return model


def _check(name, m):
    n = m.A.shape[0] if m.A.ndim == 2 else -1
    if n <= 0 or n % 2:
        raise ValueError(f'{name}: A must be square of even size 2N, got shape {m.A.shape}')
    shapes = {'A': (n, n), 'B': (n, 2), 'C': (2, n), 'D': (2, 2), 'D_static': (2, 2),
              'static_gain': (2, 2), 'frequencies_hz': (n // 2,), 'damping_ratios': (n // 2,)}
    for key, shape in shapes.items():
        arr = getattr(m, key)
        if arr.shape != shape:
            raise ValueError(f'{name}: {key} has shape {arr.shape}, expected {shape}')
        if not np.all(np.isfinite(arr)):
            raise ValueError(f'{name}: {key} contains non-finite values')
    if len(m.input_names) != 2 or len(m.output_names) != 2:
        raise ValueError(f'{name}: expected 2 input and 2 output names')
    if set(m.input_names + m.output_names) - set(m.units):
        raise ValueError(f'{name}: units missing for some inputs/outputs')
    if hashlib.sha256(m.source_config.encode()).hexdigest() != m.source_sha256:
        raise ValueError(f'{name}: source_sha256 does not match source_config')
