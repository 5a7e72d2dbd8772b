"""Start installed executables as real processes and always tear them down.

Each process gets its own process group, so teardown reaches its children too:
SIGINT first (nodes shut down cleanly, the actuator goes to 0 V), SIGKILL after a timeout.
"""
import os
import pathlib
import signal
import subprocess
import sys
import time


def executable(name):
    """Path of an installed executable: ament layout first (what ``ros2 run`` runs), then bin/."""
    prefix = pathlib.Path(sys.prefix)
    for candidate in (prefix / 'lib' / 'shearpiezo_ros' / name, prefix / 'bin' / name):
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(f'executable {name!r} is not installed under {prefix}')


class ProcessGroup:
    """The processes one test started; ``stop_all`` leaves no orphan."""

    def __init__(self, log_dir):
        self.log_dir = pathlib.Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self._procs = []

    def start(self, name, *args, env=None, path=None):
        """Start installed executable ``name`` (or the one at ``path``) with ``args``.

        ``env`` replaces the environment when given. Returns the Popen.
        """
        log = open(self.log_dir / f'{name}-{len(self._procs)}.log', 'wb')
        proc = subprocess.Popen(
            [str(path or executable(name)), *args], stdout=log, stderr=subprocess.STDOUT,
            env=os.environ.copy() if env is None else env, start_new_session=True)
        proc.log_path = pathlib.Path(log.name)
        log.close()
        self._procs.append(proc)
        return proc

    def stop(self, proc, timeout=5.0):
        """SIGINT the process group, SIGKILL it if it is still there after ``timeout`` s."""
        return self.stop_many([proc], timeout)[0]

    def stop_many(self, procs, timeout=5.0):
        """``stop`` for several at once: all are signalled before any is waited for, so
        their shut-downs overlap. Returns their exit codes."""
        for proc in procs:
            _signal_group(proc, signal.SIGINT)
        deadline = time.monotonic() + timeout
        for proc in procs:
            try:
                proc.wait(max(deadline - time.monotonic(), 0.0))
            except subprocess.TimeoutExpired:
                kill(proc)
            _signal_group(proc, signal.SIGKILL)  # children that outlived their parent
        return [proc.returncode for proc in procs]

    def report(self, tail_lines=12):
        """What a failed test leaves to read: each process's state (its threads' states
        and where they wait, while it runs) and the last lines of its log."""
        parts = []
        for proc in self._procs:
            state = (f'exit {proc.returncode}' if proc.poll() is not None
                     else threads_state(proc.pid))
            lines = self.log(proc).splitlines()[-tail_lines:]
            parts.append(f'--- {proc.log_path.name} (pid {proc.pid}, {state})\n'
                         + '\n'.join(lines))
        return '\n'.join(parts)

    @staticmethod
    def kill(proc):
        """SIGKILL the process group at once: a crash, as far as the others can tell."""
        kill(proc)

    def stop_all(self):
        self.stop_many(list(reversed(self._procs)))

    @staticmethod
    def log(proc):
        return proc.log_path.read_text(errors='replace')


def kill(proc):
    """SIGKILL ``proc``'s group and wait for it; the test's probe is renewed for the next
    test (harness.probe.outlived_a_killed_process)."""
    _signal_group(proc, signal.SIGKILL)
    proc.wait()
    from harness import probe
    probe.outlived_a_killed_process()


def _signal_group(proc, sig):
    try:
        os.killpg(proc.pid, sig)
    except ProcessLookupError:
        pass


def wait_until(predicate, timeout, interval=0.05, what='condition'):
    """Poll ``predicate`` until true; raise TimeoutError naming ``what``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(interval)
    raise TimeoutError(f'{what} not reached within {timeout} s')


def _stat_fields(path):
    """The fields of a /proc stat file after the command name (which may hold spaces)."""
    return path.read_text().rsplit(')', 1)[1].split()


def stat(pid):
    """(state, parent pid) of a process, or None when it is gone."""
    try:
        fields = _stat_fields(pathlib.Path(f'/proc/{pid}/stat'))
    except OSError:
        return None
    return fields[0], int(fields[1])


def threads_state(pid):
    """'threads: R x2, S (futex_wait) x5, ...' for a live process: a hung one shows how."""
    counts = {}
    for task in pathlib.Path(f'/proc/{pid}/task').glob('[0-9]*'):
        try:
            state = _stat_fields(task / 'stat')[0]
            wchan = (task / 'wchan').read_text().strip()
        except OSError:
            continue
        key = f'{state} ({wchan})' if wchan not in ('', '0') else state
        counts[key] = counts.get(key, 0) + 1
    return 'threads: ' + ', '.join(f'{k} x{n}' for k, n in sorted(counts.items()))


def alive(pid):
    """Running, not a zombie (dead and waiting for its reaper counts as gone)."""
    s = stat(pid)
    return s is not None and s[0] not in 'ZX'


def _live_with(field, value):
    """The live processes whose /proc stat field ``field`` (0: state, 1: parent, 2: process
    group) is ``value``."""
    found = []
    for path in pathlib.Path('/proc').glob('[0-9]*'):
        try:
            fields = _stat_fields(path / 'stat')
        except OSError:
            continue
        if int(fields[field]) == value and fields[0] not in 'ZX':
            found.append(int(path.name))
    return found


def children(pid):
    """The live child processes of ``pid``."""
    return _live_with(1, pid)


def group_members(pgid):
    """The live processes of process group ``pgid``."""
    return _live_with(2, pgid)


def rig_node_children(pid):
    """The live children of ``pid`` that run a rig node (not, say, graph up's discovery
    check): the node executables run as ``python <bin>/<node> ...``."""
    from shearpiezo_ros.params_files import NODE_NAMES

    def runs_a_node(child):
        try:
            argv = pathlib.Path(f'/proc/{child}/cmdline').read_bytes().split(b'\0')
        except OSError:
            return False
        return any(os.path.basename(arg.decode()) in NODE_NAMES for arg in argv[:2])
    return [child for child in children(pid) if runs_a_node(child)]
