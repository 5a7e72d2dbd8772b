"""``shearpiezo demo`` (what ``make demo`` runs): the model's headline figures, then the
paper's time-response experiment in lockstep simulation: a 1 m/s^2 base sine at f1, PPF
switched on half-way, and the steady tip amplitude without and with control.
"""
import argparse
import math
import sys

from shearpiezo_ros import paths

MODEL_FILE = 'beam_model.npz'  # what config/sim_rig.yaml simulates
# Each half of the run: a transient of this many time constants 1/(zeta_1 w_1) of the
# fundamental (e^-5 < 1 % left), then a window as long in which the amplitude is measured.
SETTLE_TIME_CONSTANTS = 5.0


def register(subparsers):
    parser = subparsers.add_parser('demo', help='model figures and a closed-loop simulation')
    parser.add_argument('--duration', type=seconds, default=4.0,
                        help='simulated seconds (at least 4 x 5 time constants of the '
                             'fundamental, about 1 s)')
    parser.add_argument('--gain', type=ppf_gain, default=0.3, help='PPF gain g, 0 <= g < 1')
    parser.set_defaults(func=run)


def seconds(text):
    """argparse type: a finite duration > 0 [s] (checked against the model in ``run``)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number of seconds") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f'must be finite and > 0 s, got {text}')
    return value


def ppf_gain(text):
    """argparse type: a gain the PPF core accepts (its own check, 0 <= g < 1)."""
    from shearpiezo_ros.ppf import PPFParameters
    try:
        value = float(text)
        PPFParameters(gain=value, damping=0.3, frequency_hz=1.0, h0=1.0)
    except ValueError as error:
        message = str(error) if 'gain' in str(error) else f"'{text}' is not a number"
        raise argparse.ArgumentTypeError(message) from None
    return value


def minimum_duration_s(model_file=MODEL_FILE):
    """Shortest run in which both halves settle, from the model's fundamental [s]."""
    from shearpiezo_ros.model_defaults import model_path
    from sim_node.model.model_file import load_reduced_model
    model = load_reduced_model(model_path(model_file))
    time_constant_s = 1.0 / (2 * math.pi * model.frequencies_hz[0] * model.damping_ratios[0])
    return float(4 * SETTLE_TIME_CONSTANTS * time_constant_s)


def run(args):
    shortest = minimum_duration_s()
    if args.duration < shortest:
        raise ValueError(f'--duration {args.duration:g} s is too short for the response to '
                         f'settle before and after PPF is switched on; give at least '
                         f'{math.ceil(shortest * 10) / 10:g} s')
    from sim_node.model import headline
    figures = headline(paths.config_path('beam_calibrated.yaml'))
    print('Reduced model of the calibrated rig (config/beam_calibrated.yaml):')
    for key, value in figures.items():
        print(f'  {key}: {value}')
    outcome = closed_loop_amplitudes(args.duration, args.gain)
    if outcome is None:
        print('shearpiezo demo: stopped before the run was over', file=sys.stderr)
        return 130
    before, after, saturated = outcome
    print(f'\nLockstep simulation, base sine 1 m/s^2 at f1, PPF g = {args.gain} on at '
          f'{args.duration / 2:.1f} s:')
    print(f'  tip amplitude, PPF off: {before * 1e6:9.2f} um')
    print(f'  tip amplitude, PPF on:  {after * 1e6:9.2f} um  ({after / before:.3f} x)')
    if saturated:
        print(f'  the PPF command hit its 200 V limit in {saturated:.1%} of the samples with '
              'PPF on: the amplifier saturates, so this is not the linear loop\'s reduction '
              '(`shearpiezo experiment time-response` gives both)')
    return 0


def closed_loop_amplitudes(duration_s, gain):
    """Steady tip amplitude [m] before and after PPF is switched on at duration_s / 2 and
    the fraction of the samples with PPF on whose command saturated, or None when a stop
    signal ended the run early. A gain the controller refuses is a
    ValueError with its reason (it was ignored before)."""
    from rclpy.parameter import Parameter

    from shearpiezo_ros import analysis, topics
    from shearpiezo_ros.nodes import common, graph_nodes
    from shearpiezo_ros.nodes.recorder import ScalarRecorder

    overrides = {'lockstep': True, 'duration_s': duration_s, 'disturbance.mode': 'sine',
                 'disturbance.amplitude_m_per_s2': 1.0}
    with graph_nodes.composed(paths.config_path('sim_rig.yaml'), overrides) as nodes:
        ppf = nodes[1]
        result = ppf.set_parameters([Parameter('gain', value=float(gain))])[0]
        if not result.successful:
            raise ValueError(f'--gain {gain}: {result.reason}')
        recorder = ScalarRecorder([topics.TIP_LASER])
        half = duration_s / 2

        def switch_on(msg):  # on the charge of each sample, before V_s reaches the PPF
            if topics.stamp_ns(msg) >= half * 1e9 and not ppf.get_parameter('enabled').value:
                ppf.set_parameters([Parameter('enabled', value=True)])

        recorder.create_subscription(topics.SENSOR_CHARGE.type, topics.SENSOR_CHARGE.name,
                                     switch_on, topics.SENSOR_CHARGE.qos)
        if common.spin_nodes([*nodes, recorder], 'events') is not None:
            return None
        t, z = recorder.arrays(topics.TIP_LASER)
        on_samples = (duration_s - half) * ppf.get_parameter('sample_rate_hz').value
        saturated = ppf.controller.saturation_count / on_samples
    settle = min(1.0, half / 2)
    return (analysis.steady_amplitude(t, z, half - settle, half),
            analysis.steady_amplitude(t, z, duration_s - settle, duration_s), saturated)
