"""Tests of shearpiezo_ros.rig.scheduling: each refusal one line and no exception, what was
granted read back, the os calls faked for both paths and one real call in a child process."""
import errno
import json
import os
import subprocess
import sys

import pytest
from hypothesis import given, strategies as st

from shearpiezo_ros.rig import scheduling
from shearpiezo_ros.rig.scheduling import apply_scheduling


def refuse(error_number):
    def call(*_args):
        raise OSError(error_number, os.strerror(error_number))
    return call


@pytest.fixture
def refusing(monkeypatch):
    """An unprivileged machine: FIFO needs CAP_SYS_NICE, mlockall is over the memlock
    limit, and the cpus asked for are not this thread's to take."""
    monkeypatch.setattr(os, 'sched_setscheduler', refuse(errno.EPERM))
    monkeypatch.setattr(os, 'sched_setaffinity', refuse(errno.EINVAL))
    monkeypatch.setattr(scheduling, '_mlockall', lambda: errno.ENOMEM)


def test_each_refused_request_is_one_line_saying_what_and_why_and_nothing_raises(refusing):
    lines = []
    granted = apply_scheduling(fifo_priority=50, lock_memory=True, cpus={7}, warn=lines.append)
    assert len(lines) == 3 and all('\n' not in line for line in lines)
    affinity, memory, fifo = lines
    assert affinity.startswith('affinity [7] refused: Invalid argument (this thread may run '
                               f'on cpus {sorted(os.sched_getaffinity(0))})')
    assert memory.startswith('mlockall refused: Cannot allocate memory (needs CAP_IPC_LOCK '
                             'or a memlock limit above the process size, RLIMIT_MEMLOCK is ')
    assert fifo.startswith('SCHED_FIFO 50 refused: Operation not permitted (needs '
                           'CAP_SYS_NICE or an rtprio limit >= 50, RLIMIT_RTPRIO is ')
    assert granted.refused == tuple(lines)
    assert granted.memory_locked is False
    assert granted.policy == scheduling.POLICIES[os.sched_getscheduler(0)]
    assert granted.affinity == tuple(sorted(os.sched_getaffinity(0)))


def test_refusals_go_to_stderr_one_line_each_by_default(refusing, capsys):
    apply_scheduling(fifo_priority=10, lock_memory=True)
    captured = capsys.readouterr()
    assert captured.out == ''
    assert [line.split(' refused: ')[0] for line in captured.err.splitlines()] == [
        'mlockall', 'SCHED_FIFO 10']


def test_mlockall_without_the_capability_says_it_needs_cap_ipc_lock(monkeypatch):
    monkeypatch.setattr(scheduling, '_mlockall', lambda: errno.EPERM)
    lines = []
    apply_scheduling(lock_memory=True, warn=lines.append)
    assert lines == ['mlockall refused: Operation not permitted (needs CAP_IPC_LOCK)']


def test_what_was_granted_is_read_back_from_the_thread(monkeypatch):
    calls = []
    monkeypatch.setattr(os, 'sched_setscheduler', lambda *args: calls.append(args))
    monkeypatch.setattr(os, 'sched_setaffinity', lambda *args: calls.append(args))
    monkeypatch.setattr(os, 'sched_getscheduler', lambda pid: os.SCHED_FIFO)
    monkeypatch.setattr(os, 'sched_getparam', lambda pid: os.sched_param(50))
    monkeypatch.setattr(os, 'sched_getaffinity', lambda pid: {1})
    monkeypatch.setattr(scheduling, '_mlockall', lambda: 0)
    lines = []
    granted = apply_scheduling(fifo_priority=50, lock_memory=True, cpus=[1], warn=lines.append)
    assert lines == []
    assert calls == [(0, [1]), (0, os.SCHED_FIFO, os.sched_param(50))]  # pinned first
    assert granted == scheduling.Granted('SCHED_FIFO', 50, (1,), True, ())
    assert json.loads(json.dumps(granted.as_dict())) == {
        'policy': 'SCHED_FIFO', 'priority': 50, 'affinity': [1], 'memory_locked': True,
        'refused': []}


def test_asking_nothing_changes_nothing_and_reports_the_thread_as_it_is(monkeypatch):
    for name in ('sched_setscheduler', 'sched_setaffinity'):
        monkeypatch.setattr(os, name, refuse(errno.EPERM))
    monkeypatch.setattr(scheduling, '_mlockall', lambda: pytest.fail('mlockall called'))
    granted = apply_scheduling(warn=lambda line: pytest.fail(line))
    assert granted.refused == () and granted.memory_locked is False
    assert granted.priority == os.sched_getparam(0).sched_priority


@given(st.one_of(st.integers(max_value=0), st.integers(min_value=100), st.booleans(),
                 st.floats(1, 99), st.text(max_size=2)))
def test_a_priority_outside_1_to_99_is_one_line_naming_it(priority):
    lines = []
    granted = apply_scheduling(fifo_priority=priority, warn=lines.append)
    assert lines == [f'SCHED_FIFO {priority!r} refused: the priority must be a whole number '
                     '1..99']
    assert granted.policy == 'SCHED_OTHER'


@pytest.mark.parametrize('cpus, why', [([-1], 'negative'), ('ab', ''), (7, 'not iterable')])
def test_cpus_that_are_not_cpu_numbers_are_one_line_each(cpus, why):
    lines = []
    apply_scheduling(cpus=cpus, warn=lines.append)
    assert len(lines) == 1 and lines[0].startswith('affinity ') and ' refused: ' in lines[0]
    assert why in lines[0]


def test_a_real_call_grants_or_refuses_each_request_in_one_line_without_a_traceback():
    """In a child process: SCHED_FIFO must not stay on a test worker. Granted or refused
    depends on the machine; either way each request is accounted for."""
    cpus = sorted(os.sched_getaffinity(0))[:1]
    child = subprocess.run(
        [sys.executable, '-c',
         'import json; from shearpiezo_ros.rig.scheduling import apply_scheduling; '
         f'print(json.dumps(apply_scheduling(1, True, {cpus}).as_dict()))'],
        capture_output=True, text=True, timeout=60)
    assert child.returncode == 0 and 'Traceback' not in child.stderr, child.stderr
    granted = json.loads(child.stdout)
    assert child.stderr.splitlines() == granted['refused']
    refused = ' '.join(granted['refused'])
    assert ((granted['policy'], granted['priority']) == ('SCHED_FIFO', 1)
            or 'SCHED_FIFO 1' in refused)
    assert granted['memory_locked'] or 'mlockall' in refused
    assert granted['affinity'] == cpus or 'affinity' in refused
