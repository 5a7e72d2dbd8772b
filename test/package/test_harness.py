"""The harness's promise: no orphan process, even for a child that ignores SIGINT."""
import os
import sys

from harness.processes import ProcessGroup, wait_until

STUBBORN = ('import os, signal, subprocess, sys, time;'
            'signal.signal(signal.SIGINT, signal.SIG_IGN);'
            'child = subprocess.Popen([sys.executable, "-c", "import signal, time;'
            'signal.signal(signal.SIGINT, signal.SIG_IGN); time.sleep(600)"]);'
            'print(child.pid, flush=True); time.sleep(600)')


def test_stop_kills_a_process_group_that_ignores_sigint(tmp_path, monkeypatch):
    group = ProcessGroup(tmp_path)
    monkeypatch.setattr('harness.processes.executable', lambda name: sys.executable)
    proc = group.start('python', '-c', STUBBORN)
    wait_until(lambda: proc.log_path.read_text().strip(), 10, what='the child started')
    child = int(proc.log_path.read_text().split()[0])
    group.stop(proc, timeout=0.5)
    assert proc.returncode is not None
    wait_until(lambda: not _alive(child), 5, what='the child gone')


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f'/proc/{pid}/stat') as stat:  # a zombie waiting for init is gone too
        return stat.read().split()[2] != 'Z'


def test_the_files_make_test_starts_first_exist(repo_root):
    """conftest.FIRST_FILES orders the parallel run: a renamed file would fall to the end."""
    from harness.order import FIRST_FILES
    missing = [name for name in FIRST_FILES if not (repo_root / 'test' / name).is_file()]
    assert not missing, missing


def test_the_probe_keeps_spinning_while_tests_destroy_their_subscriptions(probe_node):
    """Seen under load: a subscription destroyed while the probe's executor built its wait
    set raised InvalidHandle in the executor thread, and the probe was deaf from then on."""
    from harness import probe
    from shearpiezo_ros import topics
    heard = []
    publisher = probe_node.create_publisher(topics.CLOCK.type, topics.CLOCK.name,
                                            topics.CLOCK.qos)
    timer = probe_node.create_timer(0.0005, lambda: publisher.publish(topics.CLOCK.type()))
    for _ in range(1000):  # the executor wakes for every message meanwhile
        sub = probe_node.create_subscription(topics.CLOCK.type, topics.CLOCK.name,
                                             heard.append, topics.CLOCK.qos)
        probe_node.destroy_subscription(sub)
    probe_node.destroy_timer(timer)
    probe_node.destroy_publisher(publisher)
    assert probe.spinning()
