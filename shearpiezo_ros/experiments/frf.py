"""Excitation and frequency-response estimates: the identification experiment's signal side.

The H1 estimator ``H1 = S_uy / S_uu`` (Welch-averaged cross- and auto-spectra) is unbiased
by noise on the output y; the coherence ``|S_uy|^2 / (S_uu S_yy)`` is 1 for noise-free
linear data and falls where noise, leakage or nonlinearity enter.
"""
import dataclasses

import numpy as np

# The sweep stops at this fraction of the sample rate at most: above it the zero-order hold
# of the DAC and the anti-alias margin distort the response more than the paper's 1 kHz
# sweep at 10 kHz (0.1 f_s) would see.
MAX_SWEEP_FRACTION_OF_RATE = 0.4
DAC_LIMIT_V = 1.0
AMPLIFIER_GAIN_V_PER_V = 200.0


@dataclasses.dataclass(frozen=True)
class FrfEstimate:
    """An estimated frequency response y/u.

    Attributes
    ----------
    frequencies_hz : ndarray, shape (f,)
    response : ndarray of complex, shape (f,)
        y/u in (unit of y)/(unit of u).
    coherence : ndarray, shape (f,)
        Ordinary coherence, 0..1.
    """

    frequencies_hz: np.ndarray
    response: np.ndarray
    coherence: np.ndarray

    def band(self, f_min_hz, f_max_hz):
        """The estimate restricted to f_min_hz <= f <= f_max_hz."""
        keep = (self.frequencies_hz >= f_min_hz) & (self.frequencies_hz <= f_max_hz)
        return FrfEstimate(self.frequencies_hz[keep], self.response[keep],
                           self.coherence[keep])


@dataclasses.dataclass(frozen=True)
class PlantFrf:
    """The MIMO plant [z2; V_s] = [[H11, H12], [H21, H22]] [z1''; V_a] on one grid.

    Attributes
    ----------
    frequencies_hz : ndarray, shape (f,)
        Strictly increasing, >= 0.
    h11 : ndarray of complex, shape (f,)
        z2 / z1'', m/(m/s^2).
    h12 : ndarray of complex, shape (f,)
        z2 / V_a, m/V.
    h21 : ndarray of complex, shape (f,)
        V_s / z1'', V/(m/s^2).
    h22 : ndarray of complex, shape (f,)
        V_s / V_a, V/V.
    """

    frequencies_hz: np.ndarray
    h11: np.ndarray
    h12: np.ndarray
    h21: np.ndarray
    h22: np.ndarray

    def __post_init__(self):
        f = np.asarray(self.frequencies_hz, dtype=float)
        if f.ndim != 1 or f.size < 2 or not np.all(np.diff(f) > 0) or f[0] < 0:
            raise ValueError('frequencies_hz must be 1-D, >= 0 and strictly increasing')
        object.__setattr__(self, 'frequencies_hz', f)
        for name in ('h11', 'h12', 'h21', 'h22'):
            h = np.asarray(getattr(self, name), dtype=complex)
            if h.shape != f.shape or not np.all(np.isfinite(h)):
                raise ValueError(f'{name} must be finite with shape {f.shape}, got {h.shape}')
            object.__setattr__(self, name, h)

    @classmethod
    def from_matrix(cls, frequencies_hz, h):
        """From an array of shape (f, 2, 2) (rows [z2, V_s], columns [z1'', V_a])."""
        h = np.asarray(h)
        return cls(frequencies_hz, h[:, 0, 0], h[:, 0, 1], h[:, 1, 0], h[:, 1, 1])


def _signal(name, values):
    x = np.asarray(values, dtype=float)
    if x.ndim != 1 or x.size < 16:
        raise ValueError(f'{name} must be 1-D with at least 16 samples, got shape {x.shape}')
    if not np.all(np.isfinite(x)):
        raise ValueError(f'{name} must be finite (drop or fill out-of-range samples first)')
    return x


def h1_estimate(u, y, sample_rate_hz, nperseg, window='hann', noverlap=None):
    """H1 estimate of y/u with coherence from Welch cross-spectra.

    Parameters
    ----------
    u, y : array_like, shape (n,)
        Input and output, sampled together at ``sample_rate_hz`` (mean removed per segment).
    sample_rate_hz : float
        Sample rate [Hz].
    nperseg : int
        Segment length [samples]; the resolution is sample_rate_hz / nperseg. For a periodic
        excitation use one period and ``window='boxcar'``: no leakage in steady state.
    window : str
        Window of each segment: 'hann' (periodic) or 'boxcar'.
    noverlap : int, optional
        Overlap [samples], 0 <= noverlap < nperseg; nperseg // 2 by default.

    Returns
    -------
    FrfEstimate
        From 0 Hz to the Nyquist frequency; bins where u has no power give H = 0 and
        coherence 0.
    """
    u, y = _signal('u', u), _signal('y', y)
    if u.shape != y.shape:
        raise ValueError(f'u and y must have the same length, got {u.size} and {y.size}')
    if not 16 <= nperseg <= u.size:
        raise ValueError(f'nperseg must be in 16..{u.size}, got {nperseg}')
    noverlap = nperseg // 2 if noverlap is None else noverlap
    if not 0 <= noverlap < nperseg:
        raise ValueError(f'noverlap must be in 0..{nperseg - 1}, got {noverlap}')
    s_uu, s_yy, s_uy = _averaged_spectra(u, y, nperseg, noverlap, _window(window, nperseg))
    f = np.fft.rfftfreq(nperseg, 1.0 / sample_rate_hz)
    floor = 1e-12 * s_uu.max()
    excited = s_uu > floor
    h = np.where(excited, s_uy / np.where(excited, s_uu, 1.0), 0.0)
    denominator = s_uu * s_yy
    ok = excited & (denominator > 0)
    coherence = np.where(ok, np.abs(s_uy) ** 2 / np.where(ok, denominator, 1.0), 0.0)
    return FrfEstimate(f, h, np.clip(coherence, 0.0, 1.0))


def _window(name, n):
    """The segment window: periodic Hann (scipy's 'hann') or rectangular ('boxcar')."""
    if name == 'hann':
        return 0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(n) / n)
    if name == 'boxcar':
        return np.ones(n)
    raise ValueError(f"window must be 'hann' or 'boxcar', got {name!r}")


def _averaged_spectra(u, y, nperseg, noverlap, window):
    """S_uu, S_yy and S_uy = conj(U) Y, averaged over the segments of ``nperseg`` samples
    ``nperseg - noverlap`` apart (each with its mean removed, then windowed), one-sided.

    Welch's estimates up to one real factor per bin (the density scaling), which every
    ratio the estimator takes cancels. Plain numpy: importing scipy.signal took 0.5 CPU s
    of each experiment's start-up."""
    starts = np.arange(0, u.size - nperseg + 1, nperseg - noverlap)
    segments = starts[:, None] + np.arange(nperseg)

    def spectrum(x):
        parts = x[segments]
        return np.fft.rfft((parts - parts.mean(axis=1, keepdims=True)) * window, axis=1)

    u_f, y_f = spectrum(u), spectrum(y)
    return (np.mean(np.abs(u_f) ** 2, axis=0), np.mean(np.abs(y_f) ** 2, axis=0),
            np.mean(np.conj(u_f) * y_f, axis=0))


def sweep_stop_hz(requested_hz, sample_rate_hz):
    """The chirp's stop frequency at this rate, and a note when it had to be lowered.

    Returns
    -------
    (float, str or None)
        min(requested_hz, 0.4 sample_rate_hz) and, if lowered, one line saying so.
    """
    cap = MAX_SWEEP_FRACTION_OF_RATE * sample_rate_hz
    if requested_hz <= cap:
        return float(requested_hz), None
    return cap, (f'sweep stops at {cap:g} Hz (0.4 x the {sample_rate_hz:g} Hz sample rate), '
                 f'not {requested_hz:g} Hz; run at {requested_hz / 0.1:g} Hz for the paper\'s '
                 'sweep')


def chirp(sample_rate_hz, period_s, amplitude_v, f_start_hz=1.0, f_stop_hz=1000.0, periods=1,
          limit_v=DAC_LIMIT_V * AMPLIFIER_GAIN_V_PER_V):
    """A logarithmic sine sweep for the actuator, repeated ``periods`` times.

    Parameters
    ----------
    sample_rate_hz : float
        Rate of the samples [Hz].
    period_s : float
        Duration of one sweep [s]; rounded to whole samples.
    amplitude_v : float
        Amplitude at the actuator [V], 0 < amplitude_v <= limit_v.
    f_start_hz, f_stop_hz : float
        Sweep band [Hz], 0 < f_start_hz < f_stop_hz < sample_rate_hz / 2.
    periods : int
        Repetitions (the first one carries the start-up transient; drop it in the estimate).
    limit_v : float
        The largest allowed amplitude [V]: the DAC limit (1 V) times the amplifier gain
        (200 V/V) by default.

    Returns
    -------
    ndarray, shape (periods * round(period_s * sample_rate_hz),)
        Actuator voltage [V], sample k at t = k / sample_rate_hz.
    """
    if not 0 < amplitude_v <= limit_v:
        raise ValueError(f'amplitude_v must be in (0, {limit_v:g}] V (the DAC limit at the '
                         f'actuator), got {amplitude_v!r}')
    if not 0 < f_start_hz < f_stop_hz < sample_rate_hz / 2:
        raise ValueError(f'need 0 < f_start_hz < f_stop_hz < {sample_rate_hz / 2:g} Hz, got '
                         f'{f_start_hz!r}, {f_stop_hz!r}')
    n = int(round(period_s * sample_rate_hz))
    if n < 16 or not isinstance(periods, int) or periods < 1:
        raise ValueError(f'need period_s >= 16 samples and periods >= 1, got {period_s!r}, '
                         f'{periods!r}')
    # the instantaneous frequency f_start k^(t/T), k = f_stop / f_start, integrated: the
    # phase, and its sine (scipy.signal.chirp's 'logarithmic' with phi = -90 deg)
    duration_s, ratio = n / sample_rate_hz, f_stop_hz / f_start_hz
    t = np.arange(n) / sample_rate_hz
    phase = 2.0 * np.pi * f_start_hz * duration_s / np.log(ratio) * (
        ratio ** (t / duration_s) - 1.0)
    return np.tile(amplitude_v * np.sin(phase), periods)


def interpolate(estimate_f_hz, response, at_hz):
    """Complex response at ``at_hz`` by linear interpolation of magnitude and phase."""
    f = np.asarray(estimate_f_hz, dtype=float)
    # Only the grid up to the first point past at_hz: the phase is unwrapped front to back,
    # so its values there, and the result, are those of the whole grid's (the tuner
    # interpolates thousands of responses at 15 Hz, near the start of the grid).
    stop = int(np.searchsorted(f, np.max(at_hz), side='right')) + 1
    f, response = f[:stop], np.asarray(response)[:stop]
    mag = np.interp(at_hz, f, np.abs(response))
    phase = np.interp(at_hz, f, np.unwrap(np.angle(response)))
    return mag * np.exp(1j * phase)


def db(ratio):
    """20 log10 |ratio| [dB]."""
    return 20.0 * np.log10(np.abs(ratio))
