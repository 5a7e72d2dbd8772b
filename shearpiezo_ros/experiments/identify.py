"""The identification experiment's analysis: actuator chirp in, H12, H22, f1, zeta, H0 out.

The actuator is driven by a periodic logarithmic chirp, so after the first period (the
start-up transient) every period is the same steady state: with one period per segment and
a rectangular window the H1 estimate has no leakage, and the frequency resolution is
1 / period. The amplitude is the DAC limit's share the operator asks for, lowered where the
driver's slew limit would clip it (2 pi f A <= slew), so the driver applies what was asked.
Recorded signals are aligned on their stamps (sample index k = t f_s).
"""
import math

import numpy as np

from shearpiezo_ros.experiments import closed_loop, frf, modal
from shearpiezo_ros.ppf import PPFParameters

# Fraction of the driver's slew limit the chirp may use (the DAC grid adds a little).
SLEW_MARGIN = 0.8
PAPER_GAIN = 0.3
PAPER_FILTER_DAMPING = 0.3


def actuator_chirp(sample_rate_hz, period_s, amplitude_v, f_stop_hz, periods,
                   slew_rate_v_per_s, f_start_hz=1.0):
    """A periodic log chirp for the actuator, its amplitude kept under the slew limit.

    Parameters
    ----------
    sample_rate_hz, period_s, amplitude_v, f_stop_hz, periods, f_start_hz
        As :func:`shearpiezo_ros.experiments.frf.chirp` (amplitude at the actuator [V]).
    slew_rate_v_per_s : float
        The driver's slew limit [V/s]; the amplitude at instantaneous frequency f is
        min(amplitude_v, SLEW_MARGIN slew / (2 pi f)).

    Returns
    -------
    ndarray, shape (periods * round(period_s * sample_rate_hz),)
        Actuator voltage [V] of sample k.
    """
    one = frf.chirp(sample_rate_hz, period_s, amplitude_v, f_start_hz, f_stop_hz)
    t = np.arange(one.size) / sample_rate_hz
    f_inst = f_start_hz * (f_stop_hz / f_start_hz) ** (t / (one.size / sample_rate_hz))
    envelope = np.minimum(1.0, SLEW_MARGIN * slew_rate_v_per_s / (2 * math.pi * f_inst
                                                                   * amplitude_v))
    # Fade the last few cycles to 0: the next period starts at 0 V, so no step at the seam.
    fade = max(2, int(round(3 * sample_rate_hz / f_stop_hz)))
    envelope[-fade:] *= 0.5 * (1 + np.cos(np.linspace(0, math.pi, fade)))
    return np.tile(one * envelope, periods)


def on_samples(time_s, values, sample_rate_hz, n):
    """Values of a recorded series at samples 0..n-1 (by stamp); NaN where none arrived."""
    k = np.rint(np.asarray(time_s, dtype=float) * sample_rate_hz).astype(int)
    out = np.full(n, np.nan)
    keep = (k >= 0) & (k < n)
    out[k[keep]] = np.asarray(values, dtype=float)[keep]
    return out


def _complete(name, x):
    missing = np.count_nonzero(~np.isfinite(x))
    if missing:
        raise ValueError(f'identification: {missing} samples of {name} are missing or out '
                         'of range (lower the chirp amplitude)')
    return x


def estimate(applied_v, sensor_v, tip_m, sample_rate_hz, period_samples):
    """H12 = z2/V_a and H22 = V_s/V_a from whole periods of the chirp, the first dropped.

    Parameters
    ----------
    applied_v, sensor_v, tip_m : array_like, shape (n,)
        Applied actuator voltage [V], sensor voltage [V], tip displacement [m] per sample.
    sample_rate_hz : float
    period_samples : int
        Samples in one chirp period; n must hold at least 3 periods (2 for the average).

    Returns
    -------
    dict of str to FrfEstimate
        'h12' [m/V] and 'h22' [V/V].
    """
    periods = len(applied_v) // period_samples
    if periods < 3:
        raise ValueError(f'identification needs at least 3 chirp periods, got {periods}')
    use = slice(period_samples, periods * period_samples)
    u = _complete('the applied voltage', np.asarray(applied_v, dtype=float)[use])
    out = {}
    for name, label, y in (('h12', 'the tip displacement', tip_m),
                           ('h22', 'the sensor voltage', sensor_v)):
        y = _complete(label, np.asarray(y, dtype=float)[use])
        out[name] = frf.h1_estimate(u, y, sample_rate_hz, period_samples, window='boxcar',
                                    noverlap=0)
    return out


def f1_guess(frequencies_hz, h12, corner_hz):
    """The lowest clear resonance of |H12| above twice the charge-amplifier corner [Hz]:
    the lowest local maximum at least 1.5 x |H12| at 2 x corner (the quasi-static level)."""
    f = np.asarray(frequencies_hz)
    mag = np.abs(np.asarray(h12))
    start = int(np.searchsorted(f, 2 * corner_hz))
    floor = 1.5 * mag[start]
    for i in range(max(start, 1), len(f) - 1):
        if mag[i] >= mag[i - 1] and mag[i] > mag[i + 1] and mag[i] >= floor:
            return float(f[i])
    raise ValueError('identification: no resonance stands out of |H12| above '
                     f'{2 * corner_hz:.3g} Hz')


def figures(frequencies_hz, h12, h22, corner_hz, f1_guess_hz=None):
    """f1 and zeta1 (modal fit of H12, started from its half-power reading) and H0 (the
    plateau of H22), and the paper's PPF setting on them.

    Returns
    -------
    dict
        'f1_hz', 'zeta1', 'f1_half_power_hz', 'zeta1_half_power', 'h0_v_per_v',
        'mode1_share_of_h0', 'proposed' (PPFParameters: g = 0.3, zeta_f = 0.3, f_f = f1).
    """
    f = np.asarray(frequencies_hz)
    guess = f1_guess(f, h12, corner_hz) if f1_guess_hz is None else f1_guess_hz
    lo, hi = closed_loop.PEAK_BAND
    hp = modal.half_power(f, np.abs(h12), (lo * guess, hi * guess))
    fit = modal.modal_fit(f, h12, hp['natural_frequency_hz'], hp['zeta'])
    h0 = modal.h0_from_plateau(f, h22, fit['natural_frequency_hz'], fit['zeta'], corner_hz)
    return {'f1_hz': fit['natural_frequency_hz'], 'zeta1': fit['zeta'],
            'f1_half_power_hz': hp['natural_frequency_hz'], 'zeta1_half_power': hp['zeta'],
            'h0_v_per_v': h0['h0_v_per_v'], 'mode1_share_of_h0': h0['mode1_share_of_h0'],
            'proposed': paper_setting(fit['natural_frequency_hz'], h0['h0_v_per_v'])}


def paper_setting(f1_hz, h0, gain=PAPER_GAIN):
    """The paper's hand setting: zeta_f = 0.3, f_f = f1."""
    return PPFParameters(gain=gain, damping=PAPER_FILTER_DAMPING, frequency_hz=f1_hz, h0=h0)


def transient_frf(u, y, sample_rate_hz, n_fft=None):
    """y/u from one record that starts and ends at rest (a single sweep and its decay).

    The DFT of a record holding the whole response is exact on any grid, so the record is
    zero-padded to ``n_fft`` for a fine grid. No averaging: the coherence is not defined
    (NaN).

    Returns
    -------
    FrfEstimate
    """
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if u.shape != y.shape or u.ndim != 1 or u.size < 16:
        raise ValueError('transient FRF: u and y must be 1-D of one length >= 16')
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(y))):
        raise ValueError('transient FRF: samples are missing or out of range')
    n = max(n_fft or 0, u.size)
    su, sy = np.fft.rfft(u, n), np.fft.rfft(y, n)
    excited = np.abs(su) > 1e-9 * np.abs(su).max()
    h = np.where(excited, sy / np.where(excited, su, 1.0), 0.0)
    return frf.FrfEstimate(np.fft.rfftfreq(n, 1.0 / sample_rate_hz), h,
                           np.full(h.shape, np.nan))
