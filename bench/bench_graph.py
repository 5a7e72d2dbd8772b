"""Speed of the node graph, measured in one run (rates and ratios; nothing is asserted).

* lockstep steps per second, five separate processes and --composed, from the wall time of
  two runs of different simulated length (the difference cancels start-up);
* real time at 2 kHz, composed, 30 s: deadline misses and the sensor-to-actuator latency
  (sim_node publishing a sample to receiving the driver's answer), p50 and p99.
Run as `make bench`; DDS stays on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST).
"""
import os
import subprocess
import sys
import time

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 200))
SHEARPIEZO = os.path.join(os.path.dirname(sys.executable), 'shearpiezo')
RATE_HZ = 2000.0


def lockstep_wall_s(duration_s, composed):
    command = [SHEARPIEZO, 'graph', 'up', '--lockstep', '--duration', str(duration_s)]
    start = time.monotonic()
    subprocess.run(command + (['--composed'] if composed else []), check=True)
    return time.monotonic() - start


def lockstep_steps_per_s(composed, short_s=1.0, long_s=5.0):
    extra = lockstep_wall_s(long_s, composed) - lockstep_wall_s(short_s, composed)
    return (long_s - short_s) * RATE_HZ / extra


def realtime_composed(duration_s=30.0):
    import rclpy
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions

    from shearpiezo_ros import paths
    from shearpiezo_ros.nodes import common, graph_nodes
    from sim_node.node import latency_percentiles

    rclpy.init(args=['--ros-args', '--params-file', str(paths.config_path('sim_rig.yaml'))],
               signal_handler_options=SignalHandlerOptions.NO)
    try:
        nodes = graph_nodes.build_all([Parameter('duration_s', value=duration_s)])
        common.spin_nodes(nodes, 'events')
        sim = nodes[-1]
        return sim.rig.k, sim.deadline_misses, latency_percentiles(sim.latencies_s)
    finally:
        rclpy.try_shutdown()


def main():
    separate = lockstep_steps_per_s(composed=False)
    composed = lockstep_steps_per_s(composed=True)
    print(f'lockstep, separate processes: {separate:8.0f} steps/s = '
          f'{separate / RATE_HZ:.2f} x real time at {RATE_HZ:.0f} Hz')
    print(f'lockstep, composed:           {composed:8.0f} steps/s = '
          f'{composed / RATE_HZ:.2f} x real time at {RATE_HZ:.0f} Hz')
    samples, misses, latency = realtime_composed()
    print(f'real time {RATE_HZ:.0f} Hz composed, {samples} samples: {misses} deadline misses, '
          f'latency p50 {float(latency["latency_p50_s"]) * 1e6:.0f} us, '
          f'p99 {float(latency["latency_p99_s"]) * 1e6:.0f} us')


if __name__ == '__main__':
    main()
