"""Bags, measured in one run (figures printed; nothing is asserted).

* offline replay of a 60 s, 2 kHz bag holding every topic the recorder writes: speed as a
  multiple of real time in this process and through `shearpiezo bag replay`, and where the
  time goes (opening, reading the file and its message indexes, decoding V_s and the
  commands, the parameter log, the PPF core);
* bag size per simulated minute, MCAP and sqlite3;
* the block writer (``BlockBagWriter``) recording 60 s of the rig loop at 10 kHz, 8 fixed-size
  topics: messages/s and MB/s beside the floor of writing the same bytes raw in the same run;
* the recorder at the graph's lockstep rate, five processes and --composed: messages lost
  per topic against the sample count, where the missing samples are, and the recorder's CPU
  seconds per simulated second (10 s runs; 4 s with --quick or BENCH_QUICK=1).
The machine's load average is printed beside each figure. Run as `make bench` (or alone:
.venv/bin/python bench/bench_bag.py [--no-graph] [--quick]) inside a loopback-only network
namespace; DDS stays on loopback.
"""
import os
import pathlib
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np
import yaml

from machine import isolate_ros, run  # bench/ is this script's directory

isolate_ros()

BIN = pathlib.Path(sys.executable).parent
RATE_HZ, PERIOD_NS = 2000.0, 500_000
QUICK = bool(os.environ.get('BENCH_QUICK')) or '--quick' in sys.argv
INITIAL = {'enabled': True, 'gain': 0.3, 'damping': 0.3, 'frequency_hz': 29.5,
           'h0': -3.6e-5, 'sample_rate_hz': RATE_HZ, 'output_limit_v': 200.0}
SCALAR_TOPICS = ('/beam/sensor_charge', '/beam/base_acceleration', '/beam/tip_displacement',
                 '/sensor/voltage', '/laser/tip_displacement', '/controller/actuator_command',
                 '/actuator/applied_voltage')


def write_run(path, storage, seconds=60.0):
    """A bag as the recorder writes a run: every per-sample topic, /clock every 10."""
    from shearpiezo_ros import cdr
    from shearpiezo_ros.bag.store import parameter_event
    from shearpiezo_ros.ppf import SwitchedPPF
    from shearpiezo_ros.bag.store import BagWriter
    n = int(seconds * RATE_HZ)
    v_s = np.sin(np.arange(n) * 2 * np.pi * 29.5 / RATE_HZ) * 0.04
    commands = SwitchedPPF(INITIAL).block(v_s)
    with BagWriter(path, storage) as writer:
        clock = writer.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
        sample_clock = writer.add_topic('/daq/sample_clock', 'rosgraph_msgs/msg/Clock')
        scalars = {name: writer.add_topic(name, 'geometry_msgs/msg/Vector3Stamped')
                   for name in SCALAR_TOPICS}
        log = writer.add_topic('/rig/parameter_log', 'rcl_interfaces/msg/ParameterEvent')
        writer.write(log, 0, parameter_event(0, INITIAL, True))
        for k in range(n):
            stamp = k * PERIOD_NS
            writer.write(sample_clock, stamp, cdr.pack_clock(stamp))
            for name, connection in scalars.items():
                value = commands[k] if name == '/controller/actuator_command' else v_s[k]
                writer.write(connection, stamp, cdr.pack_scalar(stamp, float(value)))
            if k % 10 == 0:
                writer.write(clock, stamp, cdr.pack_clock(stamp))
    return n


def offline_replay(directory):
    """Offline replay of a 60 s bag in this process, where its time goes, and the CLI."""
    from shearpiezo_ros.bag import parameters
    from shearpiezo_ros.bag.mcap_index import Index
    from shearpiezo_ros.bag.reader import open_bag
    from shearpiezo_ros.bag.replay import replay_bag
    path = pathlib.Path(directory) / 'run60'
    started = time.perf_counter()
    n = write_run(path, 'mcap')
    print(f'wrote a 60 s bag ({n} samples, {n * 8.1:.0f} messages) in '
          f'{time.perf_counter() - started:.1f} s  [{_load()}]')
    bag = open_bag(path)
    names = ['/sensor/voltage', '/controller/actuator_command']
    best = min(_timed(lambda: replay_bag(open_bag(path))) for _ in range(3))
    replay = replay_bag(bag)
    assert replay.first_difference() is None
    parts = {'open (rosbags: topics, counts)': _timed(lambda: open_bag(path)),
             'read: file + message indexes': _timed(lambda: Index(path / 'run60.mcap'))}
    parts['decode V_s + commands (numpy)'] = _timed(
        lambda: bag.scalars_many(names)) - parts['read: file + message indexes']
    parts['parameter log (rosbags)'] = _timed(lambda: parameters.changes(bag))
    parts['PPF core (SwitchedPPF.block)'] = _timed(lambda: controller_block(replay.v_s))
    print(f'offline replay of 60 s in-process: {best:.3f} s = {60.0 / best:.0f}x real time '
          f'(best of 3)  [{_load()}]')
    for name, seconds in parts.items():
        print(f'  {name:<34} {seconds:.3f} s')
    cli = min(_timed(lambda: subprocess.run([BIN / 'shearpiezo', 'bag', 'replay', path],
                                            check=True, capture_output=True))
              for _ in range(2))
    imports = min(_timed(lambda: subprocess.run(
        [sys.executable, '-c', 'import shearpiezo_ros.bag.replay'], check=True))
        for _ in range(2))
    print(f'`shearpiezo bag replay` of 60 s: {cli:.2f} s wall = {60.0 / cli:.0f}x real time, '
          f'of which {imports:.2f} s start-up and imports (ppf imports python-control)  '
          f'[{_load()}]')
    rosbags_s = _timed(lambda: sum(1 for _ in _all(path)))
    print(f'  for comparison, rosbags reading every raw message: {rosbags_s:.2f} s '
          f'({n * 8.1 / rosbags_s:.0f} messages/s)')
    return path


def controller_block(v_s):
    from shearpiezo_ros.ppf import SwitchedPPF
    return SwitchedPPF(INITIAL).block(v_s)


def _all(path):
    from rosbags.rosbag2 import Reader
    with Reader(path) as reader:
        yield from reader.messages()


def _timed(fn):
    started = time.perf_counter()
    fn()
    return time.perf_counter() - started


def _load():
    """The 1-minute load average, printed beside each figure (the machine is shared)."""
    return f'load {os.getloadavg()[0]:.2f}'


def block_writer(directory, rate_hz=10_000, seconds=60.0, block_s=0.1):
    """60 s of the rig loop at 10 kHz as it hands the block writer its samples: every
    ``block_s``, one block per topic (the sample clock and the 7 scalar topics); beside it
    the floor, the same bytes written raw in 1 MiB pieces (both to the page cache, neither
    synced), and the packing of the messages (cdr.pack_*s), which the loop pays apart."""
    from shearpiezo_ros import cdr
    from shearpiezo_ros.bag.block_writer import BlockBagWriter
    n, per_block = int(seconds * rate_hz), int(block_s * rate_hz)
    stamps = np.arange(n, dtype=np.int64) * int(1e9 / rate_hz)
    started = time.perf_counter()
    payloads = {'/daq/sample_clock': cdr.pack_clocks(stamps)}
    v_s = np.sin(np.arange(n) * 2 * np.pi * 29.5 / rate_hz) * 0.04
    payloads.update({name: cdr.pack_scalars(stamps, v_s) for name in SCALAR_TOPICS})
    pack_s = time.perf_counter() - started
    path = pathlib.Path(directory) / 'block10k'
    started = time.perf_counter()
    with BlockBagWriter(path) as writer:
        topics = {name: writer.add_topic(name, 'rosgraph_msgs/msg/Clock' if name ==
                                         '/daq/sample_clock' else
                                         'geometry_msgs/msg/Vector3Stamped',
                                         size=rows.shape[1])
                  for name, rows in payloads.items()}
        for start in range(0, n, per_block):
            block = slice(start, start + per_block)
            for name, rows in payloads.items():
                writer.write_block(topics[name], stamps[block], rows[block])
    write_s = time.perf_counter() - started
    data = np.fromfile(path / 'block10k.mcap', dtype=np.uint8)
    raw_path = pathlib.Path(directory) / 'raw.bin'
    started = time.perf_counter()
    with raw_path.open('wb') as raw:
        for at in range(0, len(data), 1 << 20):
            raw.write(data[at:at + (1 << 20)])
    raw_s = time.perf_counter() - started
    messages, mb = n * len(payloads), len(data) / 1e6
    print(f'block writer, {seconds:.0f} s at {rate_hz / 1000:.0f} kHz, {len(payloads)} topics '
          f'({messages} messages, {mb:.0f} MB): {write_s:.2f} s = {messages / write_s / 1e6:.2f} '
          f'M messages/s, {mb / write_s:.0f} MB/s, {100 * write_s / seconds:.1f} % of a core '
          f'for the run  [{_load()}]')
    print(f'  floor, the same bytes written raw: {raw_s:.2f} s = {mb / raw_s:.0f} MB/s '
          f'({messages / raw_s / 1e6:.2f} M messages/s); packing the messages (cdr.pack_*s): '
          f'{pack_s:.2f} s')
    raw_path.unlink()


def sizes(directory, mcap_path):
    mcap_mb = _size(mcap_path) / 1e6
    sqlite = pathlib.Path(directory) / 'run60_sqlite'
    write_run(sqlite, 'sqlite3')
    print(f'bag size per simulated minute, every topic at 2 kHz: MCAP {mcap_mb:.1f} MB, '
          f'sqlite3 {_size(sqlite) / 1e6:.1f} MB')


def _size(path):
    return sum(f.stat().st_size for f in pathlib.Path(path).iterdir())


def recorder_at_lockstep(directory, composed, duration_s=10.0):
    """Run the graph in lockstep with a recorder process; count what the bag holds against
    the sample count, find where the missing samples are, and the recorder's CPU time
    (every thread of its process, from when it has subscribed to when the bag is closed)."""
    from shearpiezo_ros import paths
    from shearpiezo_ros.bag.reader import open_bag
    config = yaml.safe_load(paths.config_path('sim_rig.yaml').read_text())
    config['sim_node']['ros__parameters'].update(wait_for_subscribers='bag_recorder',
                                                 start_delay_s=2.0)
    config_path = pathlib.Path(directory) / f'graph{composed}.yaml'
    config_path.write_text(yaml.safe_dump(config))
    out = pathlib.Path(directory) / f'lockstep{"_composed" if composed else ""}'
    recorder = subprocess.Popen([BIN / 'bag_recorder', '--ros-args', '-p', f'output:={out}'],
                                start_new_session=True, stderr=subprocess.PIPE, text=True)
    for line in recorder.stderr:  # its subscriptions exist once it says so
        if 'recording' in line:
            break
    cpu_start_s = _cpu_s(recorder.pid)
    graph = subprocess.run([BIN / 'shearpiezo', 'graph', 'up', '--lockstep', '--duration',
                            str(duration_s), '--config', config_path,
                            *(['--composed'] if composed else [])],
                           capture_output=True, text=True, timeout=600)
    os.killpg(recorder.pid, signal.SIGINT)
    closing = recorder.stderr.read()
    cpu_s = _cpu_s(recorder.pid, exited=True) - cpu_start_s
    recorder.wait(timeout=60)
    line = [x for x in (graph.stderr + graph.stdout).splitlines() if 'finished:' in x]
    samples = int(duration_s * RATE_HZ)
    bag = open_bag(out)
    counts = {name: info.count for name, info in bag.topics.items()}
    lost = {name: samples - counts.get(name, 0)
            for name in ('/daq/sample_clock', *SCALAR_TOPICS)}
    print(f'recorder, lockstep {"composed" if composed else "five processes"} '
          f'{duration_s:.0f} s: {line[-1].split("finished: ")[-1] if line else "?"}  '
          f'[{_load()}]')
    print(f'  lost per topic: {lost}; /clock {samples // 10 - counts.get("/clock", 0)}')
    print(f'  where /sensor/voltage lacks samples: {_gaps(bag, samples)}')
    print(f'  recorder CPU {cpu_s:.2f} s = {cpu_s / duration_s:.2f} CPU s per simulated s, '
          f'{1e6 * cpu_s / max(sum(counts.values()), 1):.0f} us a message '
          f'({sum(counts.values())} messages)')
    if 'closed' not in closing:
        print(f'  the recorder did not close its bag: {closing.strip()[-300:]}')


def _gaps(bag, samples):
    """Runs of missing samples of /sensor/voltage: '(first sample, length), ...'."""
    k = bag.scalars('/sensor/voltage').stamp_ns // PERIOD_NS
    missing = np.setdiff1d(np.arange(samples), k - (k.min() if len(k) else 0))
    if not len(missing):
        return 'none'
    runs = np.split(missing, np.where(np.diff(missing) != 1)[0] + 1)
    return ', '.join(f'({int(r[0])}, {len(r)})' for r in runs[:8]) + (
        f' and {len(runs) - 8} more runs' if len(runs) > 8 else '')


def _cpu_s(pid, exited=False):
    """User + system CPU seconds of process ``pid`` (all its threads) so far; ``exited``:
    wait until it has exited (the figures are read before it is reaped)."""
    if exited:
        while _state(pid) not in ('Z', 'X'):
            time.sleep(0.02)
    fields = pathlib.Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def _state(pid):
    return pathlib.Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0]


def main():
    with tempfile.TemporaryDirectory() as directory:
        block_writer(directory)
        mcap_path = offline_replay(directory)
        sizes(directory, mcap_path)
        if '--no-graph' not in sys.argv:
            for composed in (False, True):
                recorder_at_lockstep(directory, composed, 4.0 if QUICK else 10.0)


if __name__ == '__main__':
    run(main)
