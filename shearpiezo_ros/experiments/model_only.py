"""The model-only fast path: every experiment's figures straight from the reduced model.

No ROS: the frequency-domain figures come from the reduced model's FRF (charge amplifier
included) through the same analysis functions the graph's recordings go through; the time
responses from the simulator's core (:class:`sim_node.rig_sim.SimulatedRig`), the charge
amplifier and the PPF core stepped in the rig's sample-answer-hold order, once linear (no
voltage limit: the prediction) and once with the 200 V limit (what the rig does). The
graph's measured figures are checked against these (f1 within 1 %, zeta within 10 %, peak
reduction within 0.5 dB where unsaturated).
"""
import math
from types import SimpleNamespace

import numpy as np

from shearpiezo_ros import model_defaults
from shearpiezo_ros.experiments import closed_loop, time_response
from shearpiezo_ros.experiments import identify as identification
from shearpiezo_ros.experiments.identify import PAPER_GAIN, paper_setting
from shearpiezo_ros.experiments.frf import PlantFrf
from shearpiezo_ros.ppf import PPFController
from shearpiezo_ros.signal_chain import ChargeAmplifier

DEFAULT_GAINS = (0.0, 0.1, 0.2, 0.3, 0.5)
RIG_ZETA1 = 0.11        # half-power damping measured on the rig
LOW_ZETA1 = 0.01        # the paper's lowered structural damping
VOLTAGE_LIMIT_V = 200.0


def load(model_file='beam_model.npz', zeta1=None):
    """The reduced model (config/ or an absolute path), mode 1 re-damped to ``zeta1``."""
    from sim_node.model import damping, model_file as mf
    model = mf.load_reduced_model(model_defaults.model_path(model_file))
    return model if zeta1 is None else damping.with_modal_damping(model, {1: zeta1})


def corner_hz(model):
    """The charge amplifier's high-pass corner 1/(2 pi R_f C_f) [Hz]."""
    return 1.0 / (2 * math.pi * model.charge_amplifier_feedback_resistance_ohm
                  * model.charge_amplifier_feedback_capacitance_f)


def frequency_grid(f1_hz, f_max_hz=1000.0):
    """0 Hz, a log grid to f_max_hz, a fine grid over the peak band, and 15 Hz exactly."""
    lo, hi = closed_loop.PEAK_BAND
    return np.unique(np.concatenate([[0.0, closed_loop.LOW_FREQUENCY_HZ],
                                     np.geomspace(0.1, f_max_hz, 2000),
                                     np.linspace(lo * f1_hz, hi * f1_hz, 3001)]))


def plant_frf(model, frequencies_hz=None):
    """The model's [z2; V_s] <- [z1''; V_a] FRF with the charge amplifier, as a PlantFrf."""
    from sim_node.model import reduce
    f = frequency_grid(model.frequencies_hz[0]) if frequencies_hz is None else frequencies_hz
    ca = SimpleNamespace(feedback_capacitance_f=model.charge_amplifier_feedback_capacitance_f,
                         feedback_resistance_ohm=model.charge_amplifier_feedback_resistance_ohm)
    return PlantFrf.from_matrix(f, reduce.reduced_frf(model, f, ca))


def identify(plant, corner_frequency_hz, f1_guess_hz=None):
    """f1, zeta1 and H0 from a plant FRF (identified or the model's) and the paper's setting.

    As :func:`shearpiezo_ros.experiments.identify.figures` on H12 and H22; without a guess,
    f1 is looked for at the lowest clear peak of the tip response H11 above the corner.
    """
    f = plant.frequencies_hz
    if f1_guess_hz is None:
        f1_guess_hz = float(f[np.argmax(np.where(f > 2 * corner_frequency_hz,
                                                 np.abs(plant.h11), 0.0))])
    return identification.figures(f, plant.h12, plant.h22, corner_frequency_hz, f1_guess_hz)


def gains_table(model, gains=DEFAULT_GAINS):
    """Predicted closed-loop figures for each g at the paper's zeta_f and f_f = f1.

    Returns
    -------
    list of dict
        Per gain: 'gain' and the figures of :func:`closed_loop.predict`.
    """
    plant = plant_frf(model)
    f1 = float(model.frequencies_hz[0])
    rows = []
    for g in gains:
        row = {'gain': float(g)}
        row.update(closed_loop.predict(paper_setting(f1, model.h0_v_per_v, g), plant, f1))
        rows.append(row)
    return rows


def simulate(model, params, sample_rate_hz, disturbance, enable_at_s, duration_s,
             limit_v=math.inf):
    """Step the rig's core: beam, charge amplifier, PPF (on from ``enable_at_s``).

    The PPF is off (0 V, filter at rest) before ``enable_at_s``; with ``limit_v`` finite the
    controller and the driver clamp at it (the rig's 200 V), with inf the loop is linear.

    Returns
    -------
    dict of ndarray
        'time_s', 'tip_m', 'command_v' (PPF output), 'applied_v'.
    """
    from sim_node.rig_sim import SimulatedRig
    rig = SimulatedRig(model, sample_rate_hz, disturbance)
    amp = ChargeAmplifier(sample_rate_hz, model.charge_amplifier_feedback_capacitance_f,
                          model.charge_amplifier_feedback_resistance_ohm)
    ppf = PPFController(params, sample_rate_hz, limit_v if math.isfinite(limit_v) else 1e300)
    n = int(round(duration_s * sample_rate_hz))
    k_on = int(round(enable_at_s * sample_rate_hz)) if math.isfinite(enable_at_s) else n
    out = {name: np.empty(n) for name in ('tip_m', 'command_v', 'applied_v')}
    for k in range(n):
        s = rig.sample()
        v_s = amp.step(s.sensor_charge_c)
        command = ppf.step(v_s) if k >= k_on else 0.0
        applied = min(max(command, -limit_v), limit_v)
        rig.advance(applied)
        out['tip_m'][k], out['command_v'][k], out['applied_v'][k] = (
            s.tip_displacement_m, command, applied)
    out['time_s'] = np.arange(n) / sample_rate_hz
    return out


def chirp_command_peak(model, params, sample_rate_hz, period_s, f_stop_hz):
    """Largest |PPF command| [V] per m/s^2 of a base log chirp (1 Hz to ``f_stop_hz`` in
    ``period_s``, then ``period_s`` of decay), linear loop: what sets the chirp amplitude
    that keeps the graph's actuator under its limit (a sweep passes f1 too fast to build
    the steady resonance, so this is below the steady-state figure)."""
    from sim_node.disturbance import DisturbanceSpec
    spec = DisturbanceSpec(mode='chirp', sweep='log', f0_hz=1.0, f1_hz=f_stop_hz,
                           amplitude_m_per_s2=1.0, duration_s=period_s)
    run = simulate(model, params, sample_rate_hz, spec, 0.0, 2 * period_s)
    return time_response.peak_abs(run['command_v'])


def _sine(model, amplitude, stop_s=math.inf):
    from sim_node.disturbance import DisturbanceSpec
    return DisturbanceSpec(mode='sine', amplitude_m_per_s2=amplitude,
                           frequency_hz=float(model.frequencies_hz[0]), stop_s=stop_s)


def time_response_figures(model, gain=PAPER_GAIN, amplitude=1.0, sample_rate_hz=2000.0,
                          event_s=6.0, duration_s=12.0, limit_v=VOLTAGE_LIMIT_V):
    """The time-response experiment on the model, linear and with the voltage limit.

    Run 1: base sine of ``amplitude`` [m/s^2] at f1, PPF on at ``event_s``: steady tip
    amplitude in the last second before and at the end. Runs 2 and 3: the sine stops at
    ``event_s``, PPF off and on throughout: settling time to SETTLING_FRACTION x the
    amplitude without PPF (:func:`time_response.figures`).

    Returns
    -------
    dict
        'predicted' (linear) and 'saturating' (limit_v), each with 'tip_amplitude_off_m',
        'tip_amplitude_on_m', 'settling_time_off_s', 'settling_time_on_s',
        'settling_bound_m', 'peak_command_v' (including the switch-on transient),
        'steady_command_v' (amplitude at the end), 'peak_applied_v', 'saturated_fraction';
        'linear_limit_m_per_s2' (base amplitude at which the linear command reaches
        limit_v); and the settings 'f1_hz', 'zeta1', 'gain', 'disturbance_amplitude_m_per_s2'.
    """
    f1 = float(model.frequencies_hz[0])
    params = paper_setting(f1, model.h0_v_per_v, gain)
    out = {'f1_hz': f1, 'zeta1': float(model.damping_ratios[0]), 'gain': float(gain),
           'disturbance_amplitude_m_per_s2': float(amplitude)}
    # With PPF off throughout (run 2) nothing is ever clamped: one run serves both loops.
    settle_off = simulate(model, params, sample_rate_hz, _sine(model, amplitude, event_s),
                          math.inf, duration_s)
    for name, limit in (('predicted', math.inf), ('saturating', limit_v)):
        switch, settle_on = (simulate(model, params, sample_rate_hz, _sine(model, amplitude, stop),
                                      enable, duration_s, limit)
                             for stop, enable in ((math.inf, event_s), (event_s, 0.0)))
        out[name] = time_response.figures(switch, settle_off, settle_on, event_s, duration_s,
                                          limit)
    out['linear_limit_m_per_s2'] = time_response.linear_limit_amplitude(
        amplitude, out['predicted']['peak_command_v'], limit_v)
    return out
