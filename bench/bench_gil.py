"""Does the rig loop share a process with rclpy, or get one of its own? The GIL decides,
so this measures it (figures printed, nothing asserted), all in one run:

(a) the floor: the loop alone in its process (no rclpy), at the start and at the end;
(b) the loop as a thread of a process that spins an rclpy executor: a node with a few
    parameters (an on-set callback that checks them), a 100 Hz timer publishing its state,
    and a storm of set_parameters at about 50/s from a second process; at Python's default
    switch interval (5 ms) and at 1e-4 and 2e-5 s;
(c) the loop in its own process (no rclpy) while a separate rclpy process takes the same
    storm.
The loop is bench_pacing.run_loop: 10 kHz, 30 us of Python work per period, rig.pacing's
defaults, ``--duration`` s (20 by default; BENCH_QUICK=1: 2 s) per run. Per run: deadline
misses, wake-up lateness p50/p99/max, the write's latency p99, the CPU of the loop's
process (in (b) the executor's with it; the loop thread's own is in the JSON), and the
parameter sets and timer ticks the node handled. ``--json`` prints
JSON instead of the table. ``--fifo PRIORITY``: the loop's thread (only) at SCHED_FIFO, as
the rig loop would ask for it; the ROS side stays time-shared.

Each part runs in processes of its own (``--role``); DDS stays on loopback
(ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST): run it inside a network namespace of its own.
"""
import argparse
import collections
import dataclasses
import json
import os
import signal
import subprocess
import sys
import threading
import time

from machine import isolate_ros, load_average, machine, run  # bench/ is this script's directory

isolate_ros()

import bench_pacing  # noqa: E402  (bench/ is this script's directory)

RATE_HZ = 10_000.0
SWITCH_INTERVALS_S = (None, 1e-4, 2e-5)  # None: Python's default, 5 ms
STORM_HZ = 50.0
TIMER_HZ = 100.0
NODE = 'gil_bench_node'
SPIN_SLICE_S = 0.1  # the executor spins in slices, to see the stop flag
CHILD_TIMEOUT_S = 300.0  # a child that has not ended by then (after its run) is a failure
PARAMETERS = {'gain': 0.3, 'zeta_f': 0.3, 'f_f_hz': 29.5, 'enabled': True}


# -- the ROS side (imported only by the roles that have one) ----------------------------
def ros_side():
    """rclpy, initialised without its signal handlers (SIGTERM ends a role here)."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    return rclpy


def stop_on_sigterm():
    """An Event set by SIGTERM."""
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    return stop


def state_topic():
    from shearpiezo_ros import topics
    return dataclasses.replace(topics.CONTROLLER_STATE, name='/gil_bench/state',
                               doc='GIL bench: the node\'s parameters at 100 Hz')


def make_node(rclpy, on_first_set=None):
    """The ROS side's shape: parameters checked on set, a 100 Hz state publisher.
    ``on_first_set()`` is called at the first parameter set (the storm is on)."""
    from rcl_interfaces.msg import SetParametersResult
    from std_msgs.msg import Float64MultiArray

    node = rclpy.create_node(NODE)
    for name, value in PARAMETERS.items():
        node.declare_parameter(name, value)
    node.counts = {'sets': 0, 'ticks': 0}

    def on_set(parameters):
        node.counts['sets'] += 1
        if node.counts['sets'] == 1 and on_first_set:
            on_first_set()
        bad = [p.name for p in parameters if p.name != 'enabled' and not p.value >= 0]
        return SetParametersResult(successful=not bad, reason=', '.join(bad))

    topic = state_topic()
    publisher = node.create_publisher(topic.type, topic.name, topic.qos)

    def tick():
        node.counts['ticks'] += 1
        values = [float(node.get_parameter(name).value) for name in PARAMETERS]
        publisher.publish(Float64MultiArray(data=values + [float(node.counts['sets'])]))

    node.add_on_set_parameters_callback(on_set)
    node.create_timer(1.0 / TIMER_HZ, tick)
    return node


def spin_until(rclpy, executor, done):
    """Spin ``executor`` in slices until the Event ``done`` is set."""
    from rclpy.task import Future
    never = Future()
    while not done.is_set():
        executor.spin_until_future_complete(never, timeout_sec=SPIN_SLICE_S)


def role_ros(args):
    """The node alone in its process until SIGTERM; prints its counts and how long it
    spun [s]."""
    rclpy = ros_side()
    from shearpiezo_ros.nodes import common
    node, stop = make_node(rclpy), stop_on_sigterm()
    executor = common.make_executor(args.executor)
    executor.add_node(node)
    begin_s = time.monotonic()
    spin_until(rclpy, executor, stop)
    print(json.dumps({**node.counts, 'seconds': time.monotonic() - begin_s}), flush=True)


def role_ros_loop(args):
    """The node and the loop in one process: the loop, a thread, starts at the first
    parameter set (the storm is on); the executor spins in the main thread meanwhile."""
    rclpy = ros_side()
    from shearpiezo_ros.nodes import common
    if args.switch_interval:
        sys.setswitchinterval(args.switch_interval)
    done, result = threading.Event(), {}

    def loop():
        before = dict(node.counts)
        result['loop'] = bench_pacing.run_loop(RATE_HZ, args.duration, args.work_iterations,
                                               fifo_priority=args.fifo)
        during = {key: node.counts[key] - before[key] for key in before}
        result['node'] = {**during, 'seconds': args.duration}
        done.set()

    thread = threading.Thread(target=loop, name='rig loop')
    node = make_node(rclpy, on_first_set=thread.start)
    executor = common.make_executor(args.executor)
    executor.add_node(node)
    spin_until(rclpy, executor, done)
    thread.join()
    print(json.dumps(result), flush=True)


def role_storm(args):
    """set_parameters on the node at STORM_HZ until SIGTERM, not waiting for the answers
    (a slow node falls behind, the storm does not; an answer not back within a second is
    dropped); also takes the node's state topic, as a recorder would. Prints 'storming' at
    the first answer, and its counts at the end."""
    rclpy = ros_side()
    from rcl_interfaces.srv import SetParameters
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from shearpiezo_ros.rig import pacing
    node, stop = rclpy.create_node('gil_bench_storm'), stop_on_sigterm()
    counts = {'sent': 0, 'answered': 0, 'dropped': 0, 'states': 0}
    topic = state_topic()
    node.create_subscription(topic.type, topic.name, lambda _: count(counts, 'states'),
                             topic.qos)
    client = node.create_client(SetParameters, f'/{NODE}/set_parameters')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    while not stop.is_set() and not client.wait_for_service(timeout_sec=SPIN_SLICE_S):
        pass

    def answered(_future):
        if count(counts, 'answered') == 1:
            print('storming', flush=True)

    pending = collections.deque()
    pacer = pacing.Pacer(STORM_HZ, spin_us=0)
    pacer.start()
    while not stop.is_set():
        gain = 0.1 + 0.01 * (count(counts, 'sent') % 50)
        future = client.call_async(SetParameters.Request(
            parameters=[Parameter('gain', value=gain).to_parameter_msg()]))
        future.add_done_callback(answered)
        pending.append(future)
        while pending and (pending[0].done() or len(pending) > STORM_HZ):
            if not pending[0].done():
                client.remove_pending_request(pending[0])
                count(counts, 'dropped')
            pending.popleft()
        while (left_ns := pacer.deadline_ns - time.monotonic_ns()) > 0:  # answers, states
            executor.spin_once(timeout_sec=left_ns / 1e9)
        pacer.wait()
    print(json.dumps(counts), flush=True)


def count(counts, key):
    """counts[key] += 1; the new count."""
    counts[key] += 1
    return counts[key]


def role_loop(args):
    print(json.dumps({'loop': bench_pacing.run_loop(
        RATE_HZ, args.duration, args.work_iterations, fifo_priority=args.fifo)}), flush=True)


ROLES = {'loop': role_loop, 'ros': role_ros, 'ros-loop': role_ros_loop, 'storm': role_storm}


# -- the runs --------------------------------------------------------------------------
def child(role, args, *extra):
    return subprocess.Popen(
        [sys.executable, __file__, '--role', role, '--duration', str(args.duration),
         '--work-iterations', str(args.work_iterations), '--executor', args.executor,
         *(['--fifo', str(args.fifo)] if args.fifo else []), *extra],
        stdout=subprocess.PIPE, text=True)


def wait_for_line(process, line):
    """Read ``process``'s stdout until ``line``; an end before it is an error."""
    for got in process.stdout:
        if got.strip() == line:
            return
    raise RuntimeError(f'{process.args[3]} ended (exit {process.wait()}) before "{line}"')


def last_json(process):
    """The JSON of ``process``'s last line, once it has ended."""
    output = process.communicate(timeout=CHILD_TIMEOUT_S)[0].strip().splitlines()
    if process.returncode or not output:
        raise RuntimeError(f'{process.args[3]}: exit {process.returncode}')
    return json.loads(output[-1])


def stopped(process):
    process.send_signal(signal.SIGTERM)
    try:
        return last_json(process)
    finally:
        end(process)


def end(process):
    """Kill ``process`` if a failure left it running."""
    if process.poll() is None:
        process.kill()
        process.wait()


def run_alone(args):
    return last_json(child('loop', args))


def run_in_process(args, switch_interval_s):
    extra = ['--switch-interval', str(switch_interval_s)] if switch_interval_s else []
    ros_loop = child('ros-loop', args, *extra)
    storm = child('storm', args)
    try:
        result = last_json(ros_loop)
    finally:
        counts = stopped(storm)
        end(ros_loop)
    return {**result, 'storm': counts}


def run_beside(args):
    ros = child('ros', args)
    storm = child('storm', args)
    try:
        wait_for_line(storm, 'storming')
        result = run_alone(args)
    finally:
        counts = stopped(storm)
        node_counts = stopped(ros)
    return {**result, 'storm': counts, 'node': node_counts}


def label_of(switch_interval_s):
    if switch_interval_s:
        return f'{switch_interval_s:g} s'
    return f'{sys.getswitchinterval():g} s (default)'


def runs(args):
    """(label, result) in the order they ran: the floor first and last."""
    results = [('(a) alone, floor', run_alone(args))]
    for switch_interval_s in SWITCH_INTERVALS_S:
        results.append((f'(b) thread beside rclpy, switch {label_of(switch_interval_s)}',
                        run_in_process(args, switch_interval_s)))
    results.append(('(c) own process, rclpy storm beside', run_beside(args)))
    results.append(('(a) alone, floor again', run_alone(args)))
    return results


def print_table(report):
    print(f'machine: {report["machine"]}')
    print(f'load average at start: {report["load_average_start"]}')
    print(f'{RATE_HZ / 1e3:g} kHz, {report["work_iterations"]} iterations of work '
          f'(= {report["work_us"]:g} us here), {report["duration_s"]:g} s per run, '
          f'executor {report["executor"]}, loop scheduling '
          f'{bench_pacing.scheduled([result["loop"] for _, result in report["runs"]])}; '
          'lateness and latency in us')
    print(f'  {"run":<50s} {bench_pacing.HEADER} {"sets/s":>6s} {"ticks/s":>7s}')
    for label, result in report['runs']:
        node = result.get('node')
        rates = ''.join(f' {node[key] / node["seconds"]:>{width}.0f}' if node
                        else f' {"-":>{width}s}' for key, width in (('sets', 6), ('ticks', 7)))
        print(f'  {label:<50s} {bench_pacing.describe(result["loop"])}{rates}')
    print('(cpu: the loop\'s process; sets/s, ticks/s: what the node handled, in (b) while '
          'the loop ran, in (c) over its life)')
    print(f'load average at end: {report["load_average_end"]}')


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float,
                        default=2.0 if os.environ.get('BENCH_QUICK') else 20.0,
                        help='seconds per run (default 20; BENCH_QUICK=1: 2)')
    parser.add_argument('--executor', choices=('events', 'single'), default='events',
                        help="the ROS side's executor (common.make_executor; default events)")
    parser.add_argument('--fifo', type=int, metavar='PRIORITY',
                        help="the loop's thread at SCHED_FIFO PRIORITY, if the machine grants "
                             "it (the ROS side stays time-shared)")
    parser.add_argument('--json', action='store_true', help='print JSON, not the table')
    parser.add_argument('--role', choices=sorted(ROLES), help=argparse.SUPPRESS)
    parser.add_argument('--work-iterations', type=int, help=argparse.SUPPRESS)
    parser.add_argument('--switch-interval', type=float, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    bench_pacing.check_arguments(parser, args)
    if args.role:
        return ROLES[args.role](args)
    report = {'machine': machine(), 'load_average_start': load_average(),
              'duration_s': args.duration, 'executor': args.executor,
              'work_us': bench_pacing.WORK_US}
    args.work_iterations = report['work_iterations'] = bench_pacing.calibrate_work(
        bench_pacing.WORK_US)
    report['runs'] = runs(args)
    bench_pacing.finish(report, args.json, print_table)


if __name__ == '__main__':
    run(main)
