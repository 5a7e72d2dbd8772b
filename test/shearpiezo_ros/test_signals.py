"""Stop signals during start-up (no rclpy): one Stopped, however many signals follow; a
teardown that hangs ends the process."""
import os
import signal
import subprocess
import sys

import pytest

from shearpiezo_ros import signals


@pytest.fixture
def installed():
    previous = signals.install()
    yield
    signals.restore(previous)


def test_a_stop_signal_raises_stopped_with_the_shells_exit_code(installed):
    with pytest.raises(signals.Stopped) as raised:
        os.kill(os.getpid(), signal.SIGTERM)
    assert raised.value.exit_code == 128 + signal.SIGTERM


def test_a_second_stop_while_the_first_is_handled_raises_nothing(installed):
    """Seen under load: graph up closed the go pipe and the parent-death SIGTERM came while
    the node handled the first Stopped, which gave a traceback instead of one line."""
    try:
        raise signals.Stopped(signal.SIGTERM)  # what wait_for_go raises on a closed pipe
    except signals.Stopped:
        os.kill(os.getpid(), signal.SIGTERM)
        os.kill(os.getpid(), signal.SIGINT)


def test_install_arms_the_handler_again(installed):
    with pytest.raises(signals.Stopped):
        os.kill(os.getpid(), signal.SIGHUP)
    signals.install()
    with pytest.raises(signals.Stopped):
        os.kill(os.getpid(), signal.SIGINT)


def test_a_stop_signal_held_back_by_deferred_raises_when_the_block_ends(installed):
    """A Ctrl-C inside numpy's import gave an ImportError traceback: held back, it is
    the interrupt it is, after the import."""
    done = []
    with pytest.raises(signals.Stopped):
        with signals.deferred():
            os.kill(os.getpid(), signal.SIGINT)
            done.append('the block went on')
    assert done == ['the block went on']


def _python(code):
    """Run ``code`` in a fresh interpreter."""
    return subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=60)


def test_a_teardown_that_hangs_holding_the_gil_ends_the_process_saying_where():
    """A hang inside the middleware's C++ keeps the GIL: a Python thread could not act.
    The hang's own end would exit 0 without a word; the bound's is status 1 and a dump."""
    done = _python(
        'import ctypes\n'
        'from shearpiezo_ros import signals\n'
        'with signals.bounded_teardown(0.5):\n'
        '    ctypes.PyDLL(None).sleep(30)  # a C call that never lets go of the GIL\n')
    assert done.returncode == 1, done.stderr
    assert 'Timeout' in done.stderr and 'line 4' in done.stderr  # where it hung


def test_a_teardown_within_its_bound_leaves_the_process_to_go_on():
    """The process outlives the bound it left: past the moment the bound would have ended
    it (read on the monotonic clock once the bound is armed, so a slow start cannot move
    that moment past the wait), it is still there."""
    done = _python(
        'import time\n'
        'from shearpiezo_ros import signals\n'
        'with signals.bounded_teardown(0.3):\n'
        '    ends = time.monotonic() + 0.3  # the latest the bound would end the process\n'
        'time.sleep(max(0.0, ends + 0.3 - time.monotonic()))  # the next graph spins\n'
        'print("went on")\n')
    assert (done.returncode, done.stdout, done.stderr) == (0, 'went on\n', '')


# A stop signal while the main thread holds the Future's own lock, as each spin slice does
# for an instant (add_done_callback, remove_done_callback): the exact moment a sim_node of
# the suite was stopped at, which then waited for that lock for good (its stack, by gdb:
# Future.remove_done_callback <- on_signal <- Future.set_result). Two stops, as graph up's
# SIGINT and the kernel's parent-death SIGTERM come.
STOP_INSIDE_THE_FUTURES_LOCK = '''
import signal, threading
from rclpy.task import Future
from shearpiezo_ros import signals
future, stops, completed = Future(), [], threading.Event()
future.add_done_callback(lambda _: completed.set())
before = signal.getsignal(signal.SIGINT)  # ignored where a shell started us in the background
on_signal = signals.CompleteOnSignal(future, stops)
with future._lock:
    signal.raise_signal(signal.SIGINT)  # to this thread: its handler runs before the next line
    signal.raise_signal(signal.SIGTERM)
    print('handled', stops, future.done(), flush=True)
completed.wait(30)
on_signal.restore()
print('completed', future.done(), signal.getsignal(signal.SIGINT) is before)
'''


def test_a_stop_inside_the_futures_lock_completes_it_once_the_lock_is_free():
    done = _python(STOP_INSIDE_THE_FUTURES_LOCK)
    assert done.returncode == 0, done.stderr
    assert done.stdout == 'handled [2, 15] False\ncompleted True True\n', done.stdout
