"""f1, its damping and H0 from measured frequency responses.

A single mode seen as displacement per force is the receptance
``a / (w_n^2 - w^2 + 2 j zeta w_n w)``. Its half-power points (|H|^2 at half the peak) satisfy
``w^2 = w_n^2 (1 - 2 zeta^2 +/- 2 zeta sqrt(1 - zeta^2))``, so with
``r = (w_2^2 - w_1^2) / (w_2^2 + w_1^2)`` and ``zeta = sin(theta)``: ``r = tan(2 theta)``.
:func:`half_power` uses this exact relation; the textbook ``(f_2 - f_1) / (2 f_n)`` is its
small-zeta limit and is 1.2 % high at the rig's zeta = 0.11. The other modes add a nearly
constant residual near f1 that biases the half-power reading; :func:`modal_fit` fits the mode
and that residual together.
"""
import math

import numpy as np
import scipy.optimize


def _crossing(f, y, level, start, step):
    """Frequency where y falls through ``level`` walking from index ``start`` by ``step``."""
    i = start
    while 0 <= i + step < len(y) and y[i + step] > level:
        i += step
    j = i + step
    if not 0 <= j < len(y):
        raise ValueError('the half-power points lie outside the frequency grid; widen it')
    t = (y[i] - level) / (y[i] - y[j])
    return f[i] + t * (f[j] - f[i])


def half_power(frequencies_hz, magnitude, band_hz=None):
    """Natural frequency and damping of the highest peak from its half-power bandwidth.

    Parameters
    ----------
    frequencies_hz : array_like, shape (f,)
        Increasing [Hz].
    magnitude : array_like, shape (f,)
        |H| (any unit) around one dominant peak.
    band_hz : (float, float), optional
        Look for the peak only in this band [Hz] (on the rig H12 peaks at mode 2).

    Returns
    -------
    dict
        'peak_frequency_hz', 'lower_hz', 'upper_hz' (where |H| = peak / sqrt 2, linear
        interpolation of |H|^2), 'natural_frequency_hz' and 'zeta' (exact for a receptance).
    """
    f = np.asarray(frequencies_hz, dtype=float)
    power = np.asarray(magnitude, dtype=float) ** 2
    if band_hz is not None:
        keep = (f >= band_hz[0]) & (f <= band_hz[1])
        f, power = f[keep], power[keep]
    if f.size < 3:
        raise ValueError('half-power: fewer than 3 frequencies in the band')
    k = int(np.argmax(power))
    level = power[k] / 2
    lower = _crossing(f, power, level, k, -1)
    upper = _crossing(f, power, level, k, +1)
    r = (upper**2 - lower**2) / (upper**2 + lower**2)
    theta = math.atan(r) / 2
    zeta = math.sin(theta)
    natural = math.sqrt((upper**2 + lower**2) / (2 * math.cos(2 * theta)))
    return {'peak_frequency_hz': float(f[k]), 'lower_hz': float(lower),
            'upper_hz': float(upper), 'natural_frequency_hz': natural, 'zeta': zeta}


def _mode(w, wn, zeta):
    return 1.0 / (wn**2 - w**2 + 2j * zeta * wn * w)


def _fit_linear(w, h, wn, zeta):
    """Best complex modal constant and residual for fixed (wn, zeta), and the misfit."""
    basis = np.column_stack([_mode(w, wn, zeta), np.ones_like(w), (w / wn) ** 2])
    coef, *_ = np.linalg.lstsq(basis, h, rcond=None)
    return coef, h - basis @ coef  # coef: modal constant, residual, its w^2 slope


def modal_fit(frequencies_hz, response, f_guess_hz, zeta_guess, band=(0.5, 2.0)):
    """Fit one mode plus a constant residual to a complex FRF around a resonance.

    ``H(w) ~ a / (w_n^2 - w^2 + 2 j zeta w_n w) + r + r2 (w / w_n)^2`` on ``band`` x
    f_guess_hz, least squares in the complex response (a, r, r2 solved linearly for each
    trial w_n, zeta); r + r2 (w / w_n)^2 is the higher modes' stiffness and first mass term.

    Parameters
    ----------
    frequencies_hz, response : array_like, shape (f,)
        FRF [Hz], complex.
    f_guess_hz, zeta_guess : float
        Start values (e.g. from :func:`half_power`).
    band : (float, float)
        Fit band as multiples of f_guess_hz.

    Returns
    -------
    dict
        'natural_frequency_hz', 'zeta', 'modal_constant' (complex a, unit of H times
        (rad/s)^2), 'residual' (complex r, unit of H), 'rms_misfit_rel' (rms misfit / rms |H|
        in the band).
    """
    f = np.asarray(frequencies_hz, dtype=float)
    h = np.asarray(response, dtype=complex)
    keep = (f >= band[0] * f_guess_hz) & (f <= band[1] * f_guess_hz)
    if keep.sum() < 6:
        raise ValueError(f'modal fit: fewer than 6 frequencies in {band[0] * f_guess_hz:g}..'
                         f'{band[1] * f_guess_hz:g} Hz')
    w, h = 2 * np.pi * f[keep], h[keep]

    def misfit(p):
        _, err = _fit_linear(w, h, 2 * np.pi * math.exp(p[0]), math.exp(p[1]))
        return np.concatenate([err.real, err.imag]) / np.sqrt(np.mean(np.abs(h) ** 2))

    start = [math.log(f_guess_hz), math.log(zeta_guess)]
    result = scipy.optimize.least_squares(misfit, start, xtol=1e-12, ftol=1e-12, gtol=1e-12)
    fn, zeta = math.exp(result.x[0]), math.exp(result.x[1])
    coef, err = _fit_linear(w, h, 2 * np.pi * fn, zeta)
    return {'natural_frequency_hz': fn, 'zeta': zeta, 'modal_constant': complex(coef[0]),
            'residual': complex(coef[1]),
            'rms_misfit_rel': float(np.sqrt(np.mean(np.abs(err) ** 2) / np.mean(np.abs(h) ** 2)))}


def charge_amplifier_high_pass(frequencies_hz, corner_hz):
    """The charge amplifier's shape relative to its pass band, s tau / (s tau + 1)."""
    s_tau = 1j * np.asarray(frequencies_hz, dtype=float) / corner_hz
    return s_tau / (s_tau + 1)


def h0_from_plateau(frequencies_hz, h22, f1_hz, zeta1, corner_hz, band=None):
    """H0, the low-frequency plateau of H22 [V/V], between the charge-amplifier corner and f1.

    On the rig there is no flat plateau: below ~3 x the corner the charge amplifier
    (corner 1/(2 pi R_f C_f) = 3.6 Hz) pulls H22 down, and mode 1 (a quarter of H0 on the
    calibrated model) lifts it towards f1. Both shapes are known once f1 and zeta1 are
    identified, so in ``band`` the measured H22 divided by the high-pass shape is fitted as
    ``H0_1 w1^2 / (w1^2 - w^2 + 2 j zeta1 w1 w) + H0_rest`` with real H0_1 (mode 1) and
    H0_rest (the quasi-static rest); H0 = H0_1 + H0_rest is the plateau both would leave.

    Parameters
    ----------
    frequencies_hz, h22 : array_like, shape (f,)
        Measured H22 (V_s / V_a, charge amplifier included).
    f1_hz, zeta1 : float
        Identified first mode.
    corner_hz : float
        Charge-amplifier high-pass corner [Hz].
    band : (float, float), optional
        Fit band [Hz]; (corner_hz, 0.8 f1_hz) by default.

    Returns
    -------
    dict
        'h0_v_per_v', 'mode1_share_of_h0', 'band_hz' (low, high).
    """
    lo, hi = band if band is not None else (corner_hz, 0.8 * f1_hz)
    if not 0 < lo < hi:
        raise ValueError(f'H0 band must satisfy 0 < low < high, got ({lo:g}, {hi:g}) Hz')
    f = np.asarray(frequencies_hz, dtype=float)
    keep = (f >= lo) & (f <= hi)
    if keep.sum() < 2:
        raise ValueError(f'H0: fewer than 2 frequencies between {lo:g} and {hi:g} Hz')
    f = f[keep]
    corrected = np.asarray(h22, dtype=complex)[keep] / charge_amplifier_high_pass(f, corner_hz)
    w, w1 = 2 * np.pi * f, 2 * np.pi * f1_hz
    mode = w1**2 * _mode(w, w1, zeta1)
    basis = np.column_stack([mode, np.ones_like(mode)])
    real_basis = np.vstack([basis.real, basis.imag])
    target = np.concatenate([corrected.real, corrected.imag])
    (h0_1, h0_rest), *_ = np.linalg.lstsq(real_basis, target, rcond=None)
    h0 = float(h0_1 + h0_rest)
    return {'h0_v_per_v': h0, 'mode1_share_of_h0': float(h0_1 / h0), 'band_hz': (lo, hi)}
