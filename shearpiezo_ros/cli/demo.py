"""``shearpiezo demo`` (what ``make demo`` runs): the model's headline figures, then the
paper's time-response experiment in lockstep simulation: a 1 m/s^2 base sine at f1, PPF
switched on half-way, and the steady tip amplitude without and with control.
"""
from shearpiezo_ros import paths


def register(subparsers):
    parser = subparsers.add_parser('demo', help='model figures and a closed-loop simulation')
    parser.add_argument('--duration', type=float, default=4.0, help='simulated seconds')
    parser.add_argument('--gain', type=float, default=0.3, help='PPF gain g')
    parser.set_defaults(func=run)


def run(args):
    from sim_node.model import headline
    figures = headline(paths.config_path('beam_calibrated.yaml'))
    print('Reduced model of the calibrated rig (config/beam_calibrated.yaml):')
    for key, value in figures.items():
        print(f'  {key}: {value}')
    before, after = closed_loop_amplitudes(args.duration, args.gain)
    print(f'\nLockstep simulation, base sine 1 m/s^2 at f1, PPF g = {args.gain} on at '
          f'{args.duration / 2:.1f} s:')
    print(f'  tip amplitude, PPF off: {before * 1e6:9.2f} um')
    print(f'  tip amplitude, PPF on:  {after * 1e6:9.2f} um  ({after / before:.3f} x)')
    return 0


def closed_loop_amplitudes(duration_s, gain):
    """Steady tip amplitude [m] before and after PPF is switched on at duration_s / 2."""
    from rclpy.parameter import Parameter

    from shearpiezo_ros import analysis, topics
    from shearpiezo_ros.nodes import common, graph_nodes
    from shearpiezo_ros.nodes.recorder import ScalarRecorder

    overrides = {'lockstep': True, 'duration_s': duration_s, 'disturbance.mode': 'sine',
                 'disturbance.amplitude_m_per_s2': 1.0}
    with graph_nodes.composed(paths.config_path('sim_rig.yaml'), overrides) as nodes:
        ppf = nodes[1]
        ppf.set_parameters([Parameter('gain', value=gain)])
        recorder = ScalarRecorder([topics.TIP_LASER])
        half = duration_s / 2

        def switch_on(msg):  # on the charge of each sample, before V_s reaches the PPF
            if topics.stamp_ns(msg) >= half * 1e9 and not ppf.get_parameter('enabled').value:
                ppf.set_parameters([Parameter('enabled', value=True)])

        recorder.create_subscription(topics.SENSOR_CHARGE.type, topics.SENSOR_CHARGE.name,
                                     switch_on, topics.SENSOR_CHARGE.qos)
        common.spin_nodes([*nodes, recorder], 'events')
        t, z = recorder.arrays(topics.TIP_LASER)
    settle = min(1.0, half / 2)
    return (analysis.steady_amplitude(t, z, half - settle, half),
            analysis.steady_amplitude(t, z, duration_s - settle, duration_s))
