"""Base-acceleration disturbance z1'' [m/s^2]: off, sine, chirp or white noise.

The value at sample k is a pure function of the :class:`DisturbanceSpec`, the sample rate
and k (time t = k / sample_rate_hz), so a run can be repeated, resumed or evaluated in
blocks of any size with identical results. Each signal is active for
``start_s <= t < stop_s`` and 0 outside; sines and chirps start at phase 0 at ``start_s``
so the acceleration starts from 0 instead of stepping.
"""
import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from shearpiezo_ros.seeded_noise import SeededNoise

MODES = ('off', 'sine', 'chirp', 'noise')
SWEEPS = ('linear', 'log')

_VALUE_BLOCK = 256  # samples value() computes at once


@dataclass(frozen=True)
class DisturbanceSpec:
    """Validated description of the disturbance; fields unused by ``mode`` are ignored.

    Attributes
    ----------
    mode : str
        One of 'off', 'sine', 'chirp', 'noise'.
    amplitude_m_per_s2 : float
        Peak acceleration of the sine and the chirp [m/s^2], >= 0.
    frequency_hz : float
        Sine frequency [Hz], > 0. Default 29.5 Hz, the fundamental of the rig.
    f0_hz, f1_hz : float
        Chirp start and end frequencies [Hz], > 0 (the paper's identification: 1 to 1000).
    duration_s : float
        Chirp sweep time [s], > 0. The chirp runs once from ``start_s``; after
        ``start_s + duration_s`` the output is 0.
    sweep : str
        'linear': instantaneous frequency f0 + (f1 - f0) t / duration.
        'log': exponential, f0 (f1/f0)^(t / duration) (equal time per decade).
    rms_m_per_s2 : float
        Standard deviation of the Gaussian white noise [m/s^2], >= 0.
    seed : int
        Noise seed, >= 0.
    start_s, stop_s : float
        Active window [s]: 0 <= start_s < stop_s; stop_s may be inf (never stops).
    """

    mode: str = 'off'
    amplitude_m_per_s2: float = 1.0
    frequency_hz: float = 29.5
    f0_hz: float = 1.0
    f1_hz: float = 1000.0
    duration_s: float = 10.0
    sweep: str = 'linear'
    rms_m_per_s2: float = 1.0
    seed: int = 0
    start_s: float = 0.0
    stop_s: float = math.inf

    def __post_init__(self):
        for name, choices in (('mode', MODES), ('sweep', SWEEPS)):
            if getattr(self, name) not in choices:
                raise ValueError(f'{name} must be one of {choices}, got {getattr(self, name)!r}')
        for name in ('amplitude_m_per_s2', 'rms_m_per_s2', 'start_s'):
            _check_number(name, getattr(self, name), minimum=0.0, strict=False)
        for name in ('frequency_hz', 'f0_hz', 'f1_hz', 'duration_s'):
            _check_number(name, getattr(self, name), minimum=0.0, strict=True)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f'seed must be an integer >= 0, got {self.seed!r}')
        if not (isinstance(self.stop_s, (int, float)) and not isinstance(self.stop_s, bool)
                and self.stop_s > self.start_s):  # NaN fails the comparison
            raise ValueError(f'stop_s must be a number > start_s ({self.start_s!r}), '
                             f'got {self.stop_s!r}')

    @classmethod
    def from_dict(cls, values):
        """Build from a mapping of field names (e.g. ROS parameters or YAML).

        Raises
        ------
        ValueError
            For an unknown field name or an invalid value, naming the field.
        """
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown:
            raise ValueError(f'unknown disturbance field {unknown[0]!r}; '
                             f'known: {", ".join(sorted(names))}')
        return cls(**values)

    def to_dict(self):
        """The fields as a plain dict (inverse of :meth:`from_dict`)."""
        return dataclasses.asdict(self)


def _check_number(name, value, minimum, strict):
    ok = (isinstance(value, (int, float)) and not isinstance(value, bool)
          and math.isfinite(value) and (value > minimum if strict else value >= minimum))
    if not ok:
        relation = '>' if strict else '>='
        raise ValueError(f'{name} must be a finite number {relation} {minimum}, got {value!r}')


class BaseDisturbance:
    """Generator of the base acceleration z1''[k] [m/s^2], switchable at runtime.

    Parameters
    ----------
    sample_rate_hz : float
        Sampling rate [Hz], > 0.
    spec : DisturbanceSpec, optional
        Initial configuration (default: off).
    """

    def __init__(self, sample_rate_hz, spec=None):
        _check_number('sample_rate_hz', sample_rate_hz, minimum=0.0, strict=True)
        self.sample_rate_hz = float(sample_rate_hz)
        self.configure(DisturbanceSpec() if spec is None else spec)

    @property
    def spec(self):
        """The :class:`DisturbanceSpec` in force."""
        return self._spec

    def configure(self, spec):
        """Switch to ``spec`` (a :class:`DisturbanceSpec` or a mapping of its fields).

        Times in the spec are absolute (sample index / rate), so switching mid-run to a
        spec whose ``start_s`` is past continues the signal as if it had started then.

        Raises
        ------
        ValueError
            If the spec is invalid; the configuration in force is then unchanged.
        """
        if not isinstance(spec, DisturbanceSpec):
            spec = DisturbanceSpec.from_dict(spec)
        self._spec = spec
        self._noise = SeededNoise(spec.seed)
        self._value_cache = (0, [])  # (first sample, values) of the block value() serves

    def value(self, k):
        """z1'' at sample ``k`` (int >= 0) [m/s^2]; equal to ``block(k, 1)[0]``.

        Served from a block computed ahead, so a node stepping sample by sample pays the
        vectorised cost once per block.
        """
        first, values = self._value_cache
        if not first <= k < first + len(values):
            first, values = k, self.block(k, _VALUE_BLOCK).tolist()
            self._value_cache = (first, values)
        return values[k - first]

    def prepare(self, k0, n):
        """Compute samples ``k0 .. k0 + n - 1`` now (32 bytes a sample), for :meth:`value`
        to serve: a real-time loop then never pays a block (about 60 us every 256 samples)
        inside a period."""
        self._value_cache = (k0, self.block(k0, n).tolist())

    def block(self, k0, n):
        """z1'' at samples ``k0 .. k0 + n - 1`` [m/s^2], shape (n,)."""
        for name, value in (('k0', k0), ('n', n)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) \
                    or value < 0:
                raise ValueError(f'{name} must be an integer >= 0, got {value!r}')
        k = np.arange(k0, k0 + n)
        spec = self._spec
        t = k / self.sample_rate_hz
        active = (t >= spec.start_s) & (t < spec.stop_s)
        tau = t - spec.start_s  # time since the signal started
        if spec.mode == 'off':
            signal = np.zeros(n)
        elif spec.mode == 'sine':
            signal = spec.amplitude_m_per_s2 * np.sin(2 * np.pi * spec.frequency_hz * tau)
        elif spec.mode == 'chirp':
            signal = spec.amplitude_m_per_s2 * np.sin(_chirp_phase(spec, tau))
            active &= tau < spec.duration_s
        else:
            signal = spec.rms_m_per_s2 * self._standard_noise(k)
        return np.where(active, signal, 0.0)

    def _standard_noise(self, k):
        """Unit-variance white noise at the sample indices ``k``."""
        return self._noise.at_indices(k)


def _chirp_phase(spec, tau):
    """Phase [rad] of the chirp ``tau`` seconds after its start (0 at tau = 0)."""
    if spec.sweep == 'linear':
        rate = (spec.f1_hz - spec.f0_hz) / spec.duration_s
        return 2 * np.pi * (spec.f0_hz * tau + 0.5 * rate * tau ** 2)
    if spec.f1_hz == spec.f0_hz:
        return 2 * np.pi * spec.f0_hz * tau
    growth = math.log(spec.f1_hz / spec.f0_hz) / spec.duration_s
    return 2 * np.pi * spec.f0_hz * np.expm1(growth * tau) / growth
