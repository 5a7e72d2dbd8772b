"""Closed-loop responses under PPF and the figures the paper reads from them.

Positive feedback V_a = K V_s (see :mod:`shearpiezo_ros.ppf` for K and the conventions).
On FRF arrays: base to tip ``z2/z1'' = H11 + H12 K (1 - H22 K)^-1 H21`` (the PPF core's
:func:`~shearpiezo_ros.ppf.closed_loop_base_to_tip`), actuator to sensor with a voltage
added to the command ``V_s/V_a = H22 / (1 - H22 K)``, and base to command
``V_a/z1'' = K H21 / (1 - H22 K)`` (what sets the voltage a disturbance calls for).
"""
import numpy as np

from shearpiezo_ros import ppf
from shearpiezo_ros.experiments.frf import db, interpolate

# The resonance peak is read in [0.5, 2] x f1: wide enough for the two peaks PPF splits
# mode 1 into, below mode 2 (143 Hz on the rig, 4.9 f1).
PEAK_BAND = (0.5, 2.0)
LOW_FREQUENCY_HZ = 15.0


def sensor_response(params, plant):
    """Closed-loop V_s/V_a [V/V] for a voltage added to the PPF command, shape (f,)."""
    k = ppf.controller_frequency_response(params, plant.frequencies_hz)
    return plant.h22 / (1.0 - plant.h22 * k)


def command_per_base(params, plant):
    """Closed-loop PPF command per base acceleration V_a/z1'' [V/(m/s^2)], shape (f,)."""
    k = ppf.controller_frequency_response(params, plant.frequencies_hz)
    return k * plant.h21 / (1.0 - plant.h22 * k)


def tip_response(params, plant):
    """Closed-loop z2/z1'' [m/(m/s^2)], shape (f,)."""
    return ppf.closed_loop_base_to_tip(params, plant.frequencies_hz, plant.h11, plant.h12,
                                       plant.h21, plant.h22)


def band_peak(frequencies_hz, response, f1_hz, band=PEAK_BAND):
    """(max |response|, its frequency [Hz]) in band x f1_hz."""
    f = np.asarray(frequencies_hz)
    keep = np.flatnonzero((f >= band[0] * f1_hz) & (f <= band[1] * f1_hz))
    if keep.size == 0:
        raise ValueError(f'no frequencies in the peak band {band[0] * f1_hz:g}..'
                         f'{band[1] * f1_hz:g} Hz')
    mag = np.abs(np.asarray(response)[keep])
    i = int(np.argmax(mag))
    return float(mag[i]), float(f[keep[i]])


def peak_reduction_db(frequencies_hz, open_loop, closed_loop, f1_hz, band=PEAK_BAND):
    """How far control lowers the resonance peak [dB]: 20 log10(peak open / peak closed),
    both peaks taken in band x f1_hz (> 0: suppression)."""
    return float(db(band_peak(frequencies_hz, open_loop, f1_hz, band)[0]
                    / band_peak(frequencies_hz, closed_loop, f1_hz, band)[0]))


def gain_change_db(frequencies_hz, open_loop, closed_loop, at_hz=LOW_FREQUENCY_HZ):
    """Change of |H| at ``at_hz`` from control [dB] (> 0: a rise), interpolated."""
    return float(db(interpolate(frequencies_hz, closed_loop, at_hz)
                    / interpolate(frequencies_hz, open_loop, at_hz)))


def predict(params, plant, f1_hz, at_hz=LOW_FREQUENCY_HZ, band=PEAK_BAND):
    """The closed-loop figures of one PPF setting on one plant.

    Parameters
    ----------
    params : shearpiezo_ros.ppf.PPFParameters
    plant : shearpiezo_ros.experiments.frf.PlantFrf
        Should include 0 Hz (the DC gain margin 1/g) and a fine grid around f1.
    f1_hz : float
        First natural frequency [Hz] (centre of the peak band).

    Returns
    -------
    dict
        'peak_reduction_db' and 'lf_gain_change_db_15hz' of z2/z1'';
        'sensor_peak_reduction_db' and 'sensor_lf_gain_change_db_15hz' of V_s/V_a;
        'closed_peak_frequency_hz' (of z2/z1''); 'command_v_per_m_per_s2_peak' (max
        |V_a/z1''| in the band, V per m/s^2, and its '..._frequency_hz'); the margins of
        :func:`shearpiezo_ros.ppf.open_loop_margins` ('gain_margin_db', 'phase_margin_deg',
        'modulus_margin', ...).
    """
    f = plant.frequencies_hz
    tip = tip_response(params, plant)
    sensor = sensor_response(params, plant)
    command_peak, command_f = band_peak(f, command_per_base(params, plant), f1_hz, band)
    out = {'peak_reduction_db': peak_reduction_db(f, plant.h11, tip, f1_hz, band),
           'lf_gain_change_db_15hz': gain_change_db(f, plant.h11, tip, at_hz),
           'sensor_peak_reduction_db': peak_reduction_db(f, plant.h22, sensor, f1_hz, band),
           'sensor_lf_gain_change_db_15hz': gain_change_db(f, plant.h22, sensor, at_hz),
           'closed_peak_frequency_hz': band_peak(f, tip, f1_hz, band)[1],
           'command_v_per_m_per_s2_peak': command_peak,
           'command_v_per_m_per_s2_peak_frequency_hz': command_f}
    out.update(ppf.open_loop_margins(params, f, plant.h22))
    return out


def loop_gain(params, plant):
    """The positive-feedback loop gain L = H22 K on the plant's grid (for a Nyquist plot)."""
    return plant.h22 * ppf.controller_frequency_response(params, plant.frequencies_hz)
