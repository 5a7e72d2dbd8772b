"""The rig loop (``shearpiezo rig loop``) in real time on this machine, beside its floor.

At 2, 5, 10 and 20 kHz, ``--duration`` s each (30 by default; BENCH_QUICK=1: 2 s): the
bare pacing floor (rig.pacing with no work, in this process, at the same scheduling) and
then the loop itself (its own process, the four cores and the simulation backend, the PPF
closed against a base sine, the ROS side beside it), taking turns so the machine's load
weighs on both. At 10 kHz again with every sample recorded, and with a storm beside it (50
parameter sets a second on /ppf_controller and an e-stop + re-arm every second, from
another process, not waiting for the answers). Per run: deadline misses, wake-up lateness
p50/p99/max, the write's time after the period's start p50/p99/max, the loop's CPU; the
highest rate under 0.1 % misses. ``--fifo PRIORITY`` asks SCHED_FIFO for the loop and the
floor (50 by default; 0: time-shared); where refused, the run says so. Figures are printed,
nothing is asserted. DDS stays on loopback: run it inside ``unshare -n`` as the tests do.
"""
import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time

import yaml
from bench_pacing import run_loop
from machine import load_average, machine, run  # bench/ is this script's directory

from shearpiezo_ros import paths

RATES_HZ = (2000.0, 5000.0, 10000.0, 20000.0)
VARIANT_RATE_HZ = 10000.0
MAX_MISS_FRACTION = 1e-3  # "real time": under 0.1 % of the deadlines missed
STORM_HZ = 50.0
STORM_START_S = 10.0  # the storm outlasts the loop's start-up by this much


def driven_config(directory):
    """The simulated rig with the PPF closed against a base sine at f1."""
    config = yaml.safe_load(paths.config_path('sim_rig.yaml').read_text())
    config['ppf_controller']['ros__parameters'].update(enabled=True, gain=0.3)
    config['sim_node']['ros__parameters']['disturbance'].update(amplitude_m_per_s2=5.0)
    path = pathlib.Path(directory) / 'driven.yaml'
    path.write_text(yaml.safe_dump(config))
    return path


def floor(rate_hz, duration_s, fifo):
    run = run_loop(rate_hz, duration_s, 0, fifo_priority=fifo)
    return {'misses': run['misses'], 'miss_fraction': run['miss_fraction'],
            'wake_late_us': run['wake_lateness_us'], 'write_latency_us': run['write_latency_us'],
            'loop_cpu_fraction': run['cpu_loop'], 'scheduling': run['scheduling']}


def loop(config, rate_hz, duration_s, fifo, record=None):
    from shearpiezo_ros.nodes import rig_loop
    scheduling = {'fifo_priority': fifo or None, 'lock_memory': bool(fifo), 'cpus': None}
    result = rig_loop.run(config, rate_hz, duration_s, record, True, 1.0, 0.05, scheduling)
    keys = ('samples', 'deadline_misses', 'miss_fraction', 'wake_late_us', 'write_latency_us',
            'loop_cpu_fraction', 'scheduling', 'bag_messages', 'ended')
    return {k: result[k] for k in keys}


def storm(duration_s):
    """A process setting /ppf_controller's gain STORM_HZ times a second and e-stopping and
    re-arming the driver once a second, for ``duration_s``."""
    code = STORM.format(hz=STORM_HZ, duration=duration_s)
    return subprocess.Popen([sys.executable, '-c', code], stdout=subprocess.PIPE, text=True)


STORM = '''
import time, rclpy
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger
rclpy.init()
node = rclpy.create_node('bench_loop_storm')
sets = node.create_client(SetParameters, '/ppf_controller/set_parameters')
estop = node.create_client(Trigger, '/actuator_driver/emergency_stop')
arm = node.create_client(Trigger, '/actuator_driver/arm')
for client in (sets, estop, arm):
    client.wait_for_service(timeout_sec=60)
counts = dict(sets=0, estops=0, arms=0)
start = time.monotonic()
end = start + {duration}
k = 0
while time.monotonic() < end:
    while time.monotonic() < start + k / {hz}:  # answers and the like until the next slot
        rclpy.spin_once(node, timeout_sec=max(0.0, start + k / {hz} - time.monotonic()))
    gain = 0.2 + 0.01 * (k % 20)
    sets.call_async(SetParameters.Request(
        parameters=[Parameter('gain', value=gain).to_parameter_msg()]))
    counts['sets'] += 1
    if k % int({hz}) == 0:
        estop.call_async(Trigger.Request()); counts['estops'] += 1
    if k % int({hz}) == int({hz}) // 2:
        arm.call_async(Trigger.Request()); counts['arms'] += 1
    k += 1
print(counts, flush=True)
'''


def describe(run):
    late, write = run['wake_late_us'], run['write_latency_us']
    return (f'{run["miss_fraction"]:>8.3%} {late["p50"]:>7.1f} {late["p99"]:>8.1f} '
            f'{late["max"]:>9.0f} {write["p99"]:>8.1f} {run["loop_cpu_fraction"]:>5.0%}')


HEADER = f'{"misses":>8s} {"late p50":>7s} {"late p99":>8s} {"late max":>9s} {"write p99":>8s} {"cpu":>5s}'


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float,
                        default=2.0 if os.environ.get('BENCH_QUICK') else 30.0,
                        help='seconds per run (default 30; BENCH_QUICK=1: 2)')
    parser.add_argument('--fifo', type=int, default=50, metavar='PRIORITY',
                        help='SCHED_FIFO priority of the loop and the floor (default 50; 0: '
                             'time-shared)')
    parser.add_argument('--json', action='store_true', help='print JSON, not the table')
    args = parser.parse_args(argv)
    if not args.duration > 0:
        parser.error(f'--duration {args.duration:g}: must be > 0 s')
    fifo = args.fifo or None
    report = {'machine': machine(), 'load_average_start': load_average(),
              'duration_s': args.duration, 'fifo_priority': fifo, 'rates': {}}
    with tempfile.TemporaryDirectory() as tmp:
        config = driven_config(tmp)
        for rate in RATES_HZ:
            report['rates'][rate] = {'floor': floor(rate, args.duration, fifo),
                                     'loop': loop(config, rate, args.duration, fifo)}
        rate = VARIANT_RATE_HZ
        recorded = loop(config, rate, args.duration, fifo, pathlib.Path(tmp) / 'bag')
        stormer = storm(args.duration + STORM_START_S)
        stormed = loop(config, rate, args.duration, fifo)
        stormed['storm'] = stormer.communicate(timeout=args.duration + 120)[0].strip()
        report['variants'] = {'floor': floor(rate, args.duration, fifo),
                              'recording': recorded, 'storm': stormed}
    real_time = [r for r, runs in report['rates'].items()
                 if runs['loop']['miss_fraction'] < MAX_MISS_FRACTION]
    report['highest_real_time_rate_hz'] = max(real_time) if real_time else None
    report['load_average_end'] = load_average()
    if args.json:
        print(json.dumps(report))
        return 0
    print(f'rig loop bench: {report["machine"]}; load {report["load_average_start"]} -> '
          f'{report["load_average_end"]}; {args.duration:g} s per run, SCHED_FIFO {fifo}')
    print(f'{"":>22s} {HEADER}')
    for rate, runs in report['rates'].items():
        for kind in ('floor', 'loop'):
            print(f'{rate:>8.0f} Hz {kind:>11s} {describe(runs[kind])}')
    for kind, run in report['variants'].items():
        print(f'{VARIANT_RATE_HZ:>8.0f} Hz {kind:>11s} {describe(run)}')
    bag = report['variants']['recording']['bag_messages']
    print(f'recorded: {bag}')
    print(f'storm: {report["variants"]["storm"]["storm"]}')
    print(f'highest rate under {MAX_MISS_FRACTION:.1%} misses: '
          f'{report["highest_real_time_rate_hz"]}')
    return 0


if __name__ == '__main__':
    run(main)
