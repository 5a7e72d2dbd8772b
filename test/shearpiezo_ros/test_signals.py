"""Stop signals during start-up (no rclpy): one Stopped, however many signals follow."""
import os
import signal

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
