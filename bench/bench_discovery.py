"""What the package's Fast DDS profile (shearpiezo_ros/dds_profile.py) buys, beside this
machine's start-up floor, measured in one run (figures printed, nothing asserted).

For each setting, the package's profile and Fast DDS's own defaults (a user profile file
that sets nothing, which the package then leaves alone):
* ``shearpiezo param get /ppf_controller gain`` against the four rig nodes, idle, in
  processes of their own: the wall time of each call, start-up to answer;
* ``shearpiezo graph up --duration D``: the wall time from sim_node's ``finished:`` line to
  the command's exit (the last samples' acknowledgements, then the stop).
The floor: a Python process that imports rclpy and numpy and exits (as bench/suite_time.py).

    python bench/bench_discovery.py [--calls N] [--runs N]    (BENCH_QUICK=1: 2 and 1)
"""
import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time

from machine import isolate_ros, load_average, machine, run  # bench/ is this script's directory

isolate_ros()

from suite_time import startup_floor_s  # noqa: E402

from shearpiezo_ros import dds_profile, paths  # noqa: E402

BIN = os.path.dirname(sys.executable)
RIG_NODES = ('actuator_driver', 'ppf_controller', 'sensor_acquisition', 'tip_laser')
FINISHED = re.compile(rb'\[sim_node\]: finished: ')
# Fast DDS's defaults: a user's profile file (so the package sets none) whose one profile is
# not a default one. Fast DDS 3 reads FASTDDS_*, Fast DDS 2 FASTRTPS_*: each its own file.
UNUSED = '<participant profile_name="unused"/>'
NEUTRAL = {'FASTDDS_DEFAULT_PROFILES_FILE':
           f'<dds xmlns="http://www.eprosima.com"><profiles>{UNUSED}</profiles></dds>',
           'FASTRTPS_DEFAULT_PROFILES_FILE':
           '<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">'
           f'{UNUSED}</profiles>'}


def neutral_environment(directory):
    """The environment of the Fast DDS defaults setting: the release's own variable only."""
    variable, _ = dds_profile.installed_release()
    path = os.path.join(directory, 'neutral.xml')
    with open(path, 'w') as file:
        file.write(NEUTRAL[variable])
    return {**os.environ, variable: path}


def param_get_times(env, calls):
    """Wall seconds of each of ``calls`` ``param get`` calls against idle rig nodes."""
    config = str(paths.config_path('sim_rig.yaml'))
    nodes = [subprocess.Popen([os.path.join(BIN, name), '--ros-args', '--params-file', config],
                              env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
             for name in RIG_NODES]
    command = [os.path.join(BIN, 'shearpiezo'), 'param', 'get', '/ppf_controller', 'gain']
    try:
        subprocess.run(command + ['--timeout', '60'], env=env, check=True, capture_output=True)
        times = []
        for _ in range(calls):
            begin = time.perf_counter()
            subprocess.run(command, env=env, check=True, capture_output=True)
            times.append(time.perf_counter() - begin)
        return times
    finally:
        for node in nodes:
            node.terminate()
        for node in nodes:
            node.wait(10)


def exit_after_finish_s(env, duration_s=0.5):
    """Wall seconds from sim_node's ``finished:`` line to the exit of ``graph up``."""
    # no look for another machine's rig nodes: only the time after the run counts here
    proc = subprocess.Popen([os.path.join(BIN, 'shearpiezo'), 'graph', 'up', '--duration',
                             str(duration_s), '--discovery-wait', '0'], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    finished_at, lines = None, []
    for line in proc.stderr:
        lines.append(line.decode(errors='replace').rstrip())
        if finished_at is None and FINISHED.search(line):
            finished_at = time.perf_counter()
    proc.wait()
    if proc.returncode != 0 or finished_at is None:
        raise RuntimeError(f'graph up ended with {proc.returncode}: ' + ' | '.join(lines[-5:]))
    return time.perf_counter() - finished_at


def describe(times):
    return (f'median {statistics.median(times):.2f} s, max {max(times):.2f} s '
            f'({len(times)} runs)')


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    quick = bool(os.environ.get('BENCH_QUICK'))  # `BENCH_QUICK=1 make bench`: a smoke run
    parser.add_argument('--calls', type=int, default=2 if quick else 10,
                        help='param get calls per setting')
    parser.add_argument('--runs', type=int, default=1 if quick else 3,
                        help='graph runs per setting')
    args = parser.parse_args(argv)
    print(f'{machine()}; load {load_average()}')
    floor_s = startup_floor_s(sys.executable)
    with tempfile.TemporaryDirectory() as directory:
        settings = {'package profile': dict(os.environ),
                    'Fast DDS defaults': neutral_environment(directory)}
        for name, env in settings.items():
            calls = param_get_times(env, args.calls)
            exits = [exit_after_finish_s(env) for _ in range(args.runs)]
            print(f'{name}: param get {describe(calls)} = {statistics.median(calls) / floor_s:.1f}'
                  f' start-up floors; graph up exit after finished: {describe(exits)}')
    print(f'start-up floor {floor_s:.3f} s; load {load_average()}')


if __name__ == '__main__':
    run(main)
