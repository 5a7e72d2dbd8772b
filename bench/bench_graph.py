"""Speed of the node graph, measured in one run (rates and ratios; nothing is asserted).

* lockstep steps per second, five separate processes and --composed, as sim_node reports
  them when it finishes (first sample to last, start-up excluded);
* real time at 2 kHz, composed, 30 s: deadline misses and the sensor-to-actuator latency
  (sim_node publishing a sample to receiving the driver's answer in time), p50 and p99;
* the machine's own floor: a fixed piece of Python work once per 2 kHz period, its
  p50 and p99 and how often it overran the period.
Run as `make bench`; DDS stays on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST).
"""
import os
import re
import subprocess
import sys
import time

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 200))
SHEARPIEZO = os.path.join(os.path.dirname(sys.executable), 'shearpiezo')
RATE_HZ = 2000.0
FINISHED = re.compile(r'finished: (\d+) samples in ([\d.]+) s wall')


def lockstep_steps_per_s(composed, duration_s=10.0):
    command = [SHEARPIEZO, 'graph', 'up', '--lockstep', '--duration', str(duration_s)]
    run = subprocess.run(command + (['--composed'] if composed else []), check=True,
                         capture_output=True, text=True)
    samples, wall_s = FINISHED.search(run.stderr + run.stdout).groups()
    return int(samples) / float(wall_s)


def realtime_composed(duration_s=30.0):
    from shearpiezo_ros import paths
    from shearpiezo_ros.nodes import common, graph_nodes

    with graph_nodes.composed(paths.config_path('sim_rig.yaml'),
                              {'duration_s': duration_s}) as nodes:
        common.spin_nodes(nodes, 'events')
        sim = nodes[-1]
        return sim.rig.k, sim.deadline_misses, [sim.latency.percentile(q) for q in (50, 99)]


def machine_spread(samples=60000, work=2500):
    """A fixed piece of Python work (about the graph's per-sample cost) once per 2 kHz
    period for 30 s: p50 and p99 of its duration [us], and how often it overran a period,
    the misses this machine alone would cause."""
    durations, deadline = [], time.perf_counter()
    for _ in range(samples):
        deadline += 1.0 / RATE_HZ
        start = time.perf_counter()
        sum(j * j for j in range(work))
        durations.append(time.perf_counter() - start)
        time.sleep(max(0.0, deadline - time.perf_counter()))
    overruns = sum(d > 1.0 / RATE_HZ for d in durations)
    durations.sort()
    return [durations[int(q * (samples - 1))] * 1e6 for q in (0.5, 0.99)] + [overruns]


def main():
    separate = lockstep_steps_per_s(composed=False)
    composed = lockstep_steps_per_s(composed=True)
    print(f'lockstep, separate processes: {separate:8.0f} steps/s = '
          f'{separate / RATE_HZ:.2f} x real time at {RATE_HZ:.0f} Hz')
    print(f'lockstep, composed:           {composed:8.0f} steps/s = '
          f'{composed / RATE_HZ:.2f} x real time at {RATE_HZ:.0f} Hz')
    samples, misses, latency = realtime_composed()
    print(f'real time {RATE_HZ:.0f} Hz composed, {samples} samples: {misses} deadline misses '
          f'({misses / samples:.2%}), latency of the answers in time p50 '
          f'{latency[0] * 1e6:.0f} us, p99 {latency[1] * 1e6:.0f} us')
    p50, p99, overruns = machine_spread()
    print(f'machine alone: fixed Python work once per 2 kHz period for 30 s takes p50 '
          f'{p50:.0f} us, p99 {p99:.0f} us; it overran the period {overruns} times')


if __name__ == '__main__':
    main()
