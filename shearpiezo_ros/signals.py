"""How the rig's processes stop, shared by the node executables and the ``shearpiezo`` tools
(no rclpy here).

* SIGINT, SIGTERM and SIGHUP all mean "stop cleanly" (the driver ramps to 0 V); during
  start-up they raise :class:`Stopped` so that the process leaves with one line at most,
  never a KeyboardInterrupt traceback, and a SIGINT that the shell ignored for a background
  job still counts.
* A node started by ``shearpiezo graph up`` dies with it (the kernel's parent-death signal),
  so a graph killed by SIGKILL or SIGHUP leaves no orphan, and it joins DDS only once
  ``graph up`` has made sure that no other graph runs on the domain (a byte on a pipe).
* A stopping process ends in bounded time even when the middleware's teardown hangs (a Fast
  DDS deadlock on a peer's removal): after :data:`TEARDOWN_BOUND_S` s, Python's fault
  handler prints where every thread is and ends the process, status 1.
* The simulated rig keeps DDS discovery on this machine unless the user chose otherwise, and
  uses the package's Fast DDS profile unless the user has one (:mod:`.dds_profile`).
"""
import contextlib
import ctypes
import faulthandler
import os
import signal
import threading

from shearpiezo_ros import dds_profile

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
GRAPH_PID_ENV = 'SHEARPIEZO_GRAPH_PID'  # set by `graph up` for the nodes it starts
GO_FD_ENV = 'SHEARPIEZO_GO_FD'  # the pipe on which `graph up` says "start"
STARTED_FD_ENV = 'SHEARPIEZO_STARTED_FD'  # the pipe on which a node says "started"
_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
# Destroying the nodes and leaving rclpy takes well under 1 s, also on a loaded machine; a
# node past this has hung, and killing it is what a user would do by hand. By then a driver
# has ramped to 0 V (its on_shutdown comes first).
TEARDOWN_BOUND_S = 5.0


_raised = []  # the stops that raised Stopped since the last install()


class Stopped(BaseException):
    """A stop signal arrived during start-up (a BaseException, like KeyboardInterrupt, so
    that ``except Exception`` in library code does not swallow it)."""

    def __init__(self, signum):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum
        _raised.append(signum)  # the process is on its way out: see _raise_stopped

    @property
    def exit_code(self):
        """The shell's convention for "ended by signal N": 128 + N."""
        return 128 + self.signum

    @property
    def said(self):
        """How a tool says it stopped: 'interrupted' (Ctrl-C), else 'stopped by SIGTERM'."""
        return 'interrupted' if self.signum == signal.SIGINT else f'stopped by {self}'


def _raise_stopped(signum, _frame):
    # Once: a second stop (graph up closes the go pipe, then the kernel sends the
    # parent-death SIGTERM) must not raise again inside the handler of the first.
    if not _raised:
        raise Stopped(signum)


def install(handler=_raise_stopped):
    """Let every stop signal call ``handler(signum, frame)`` (default: raise Stopped, once);
    returns the previous handlers for :func:`restore`."""
    _raised.clear()
    return {sig: signal.signal(sig, handler) for sig in STOP_SIGNALS}


def restore(previous):
    for sig, handler in previous.items():
        signal.signal(sig, handler)


class CompleteOnSignal:
    """Until :meth:`restore`, a stop signal notes its number in ``stops`` and completes
    ``future`` (the rclpy Future that a spin waits on), from a thread of its own.

    Not from the handler: a handler runs on the main thread between two bytecodes, also
    inside the future's own lock (not reentrant), which every spin slice takes to add and
    remove its done callback. set_result there waited for that lock for good: a sim_node
    stopped at that instant never stopped, and a driver would hold its voltage. The
    handler takes no lock: it appends to a list and writes a byte to a pipe.
    """

    def __init__(self, future, stops):
        self._future, self._stops = future, stops
        self._read_fd, self._write_fd = os.pipe()
        os.set_blocking(self._write_fd, False)
        self._completer = threading.Thread(target=self._complete, name='stop-signal',
                                           daemon=True)
        self._completer.start()
        self._previous = install(self._handler)

    def _handler(self, signum, _frame):
        self._stops.append(signum)
        try:
            os.write(self._write_fd, b'\0')
        except BlockingIOError:  # the pipe is full of earlier stops: one is enough
            pass

    def _complete(self):
        while os.read(self._read_fd, 1):  # b'' once restore() has closed the write end
            if not self._future.done():
                self._future.set_result(True)
        os.close(self._read_fd)

    def restore(self):
        """The handlers in force before; the thread ends."""
        restore(self._previous)
        os.close(self._write_fd)
        self._completer.join()


@contextlib.contextmanager
def deferred():
    """Hold the stop signals back for the block: a Ctrl-C inside the import of a C extension
    (numpy's) surfaces as an ImportError traceback, not as an interrupt. A signal that came
    is noted, and raised again on leaving, to the handlers in force before. (Not a blocked
    signal mask: in a process with threads another thread would take the signal.)"""
    came = []
    previous = {sig: signal.signal(sig, lambda signum, _frame: came.append(signum))
                for sig in STOP_SIGNALS}
    try:
        yield
    finally:
        restore(previous)
        if came:
            signal.raise_signal(came[0])


@contextlib.contextmanager
def bounded_teardown(seconds=TEARDOWN_BOUND_S):
    """The block (tearing nodes down) ends within ``seconds`` or the process does. The
    fault handler's watchdog is a thread of its own that needs no GIL, so it acts even
    when the main thread hangs inside the middleware, holding the GIL."""
    bound_exit(seconds)
    try:
        yield
    finally:
        faulthandler.cancel_dump_traceback_later()


def bound_exit(seconds=TEARDOWN_BOUND_S):
    """The process is leaving (rclpy's shutdown, the interpreter's exit): end it within
    ``seconds`` however that goes."""
    faulthandler.dump_traceback_later(seconds, exit=True)


def say_where_a_crash_happened():
    """A fatal signal (SIGSEGV, SIGABRT, SIGBUS, SIGFPE, SIGILL) prints each thread's Python
    stack on stderr before the process dies of it, as it would have. Seen once under load: a
    ppf_controller died at its start with status -11, and nothing said where."""
    faulthandler.enable()


def prepare_dds(environ=os.environ):
    """What every entry point does before rclpy starts: discovery on this machine unless the
    user chose otherwise, and the package's Fast DDS profile unless the user has one."""
    keep_discovery_local(environ)
    dds_profile.use_package_profile(environ)


def keep_discovery_local(environ=os.environ):
    """ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST unless the user set it (or the older
    ROS_LOCALHOST_ONLY): a simulated rig must not multicast on the network, nor reach a
    real rig's nodes that share its domain id."""
    if 'ROS_AUTOMATIC_DISCOVERY_RANGE' not in environ and 'ROS_LOCALHOST_ONLY' not in environ:
        environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'


def die_with_graph():
    """In a node that ``graph up`` started: have the kernel send SIGTERM when ``graph up``
    dies, however it dies; raise Stopped if it is already gone. Returns whether ``graph
    up`` started this process."""
    try:
        parent = int(os.environ.pop(GRAPH_PID_ENV, ''))
    except ValueError:
        return False
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    except (OSError, AttributeError):  # not Linux: the graph's own stop still applies
        return True
    if os.getppid() != parent:  # it died before the prctl took effect
        raise Stopped(signal.SIGTERM)
    return True


def say_started():
    """In a node that ``graph up`` started: tell it (one byte on a pipe) that the node is
    built and about to spin, so that ``graph up`` knows when start-up is over."""
    try:
        fd = int(os.environ.pop(STARTED_FD_ENV, ''))
        os.write(fd, b'1')
        os.close(fd)
    except (ValueError, OSError):  # not started by graph up, or it is gone
        pass


def wait_for_go():
    """In a node that ``graph up`` started: block until it says "start" (one byte on the
    pipe); raise Stopped if it closed the pipe instead (it refused to start, or died)."""
    try:
        fd = int(os.environ.pop(GO_FD_ENV, ''))
    except ValueError:
        return
    try:
        go = os.read(fd, 1)
        os.close(fd)
    except OSError:  # not a pipe of ours (a stale variable): start as usual
        return
    if not go:
        raise Stopped(signal.SIGTERM)
