"""Real-time scheduling for the rig loop's thread: SCHED_FIFO, locked memory, CPU affinity.

Each request is best effort: the loop runs without what the machine refuses (a desk or a
container rarely grants SCHED_FIFO), so a refusal is one line saying what and why, never
an exception. The policy, priority and affinity apply to the calling thread (Linux
schedules threads); locked memory applies to the whole process.
"""
import ctypes
import errno
import os
import resource
import sys
from dataclasses import asdict, dataclass

MCL_CURRENT, MCL_FUTURE = 1, 2  # <sys/mman.h>
POLICIES = {os.SCHED_OTHER: 'SCHED_OTHER', os.SCHED_FIFO: 'SCHED_FIFO',
            os.SCHED_RR: 'SCHED_RR', os.SCHED_BATCH: 'SCHED_BATCH',
            os.SCHED_IDLE: 'SCHED_IDLE'}


@dataclass(frozen=True)
class Granted:
    """What the calling thread has after ``apply_scheduling``; ``refused``: one line each."""
    policy: str
    priority: int
    affinity: tuple
    memory_locked: bool
    refused: tuple = ()

    def as_dict(self):
        """For JSON (lists for the tuples)."""
        return {**asdict(self), 'affinity': list(self.affinity), 'refused': list(self.refused)}


def _mlockall():
    """mlockall(MCL_CURRENT | MCL_FUTURE): 0, or the errno of the refusal."""
    libc = ctypes.CDLL(None, use_errno=True)
    return 0 if libc.mlockall(MCL_CURRENT | MCL_FUTURE) == 0 else ctypes.get_errno()


def _why_fifo(error_number, priority):
    soft, _ = resource.getrlimit(resource.RLIMIT_RTPRIO)
    hint = {errno.EPERM: f'needs CAP_SYS_NICE or an rtprio limit >= {priority}, '
                         f'RLIMIT_RTPRIO is {soft}'}.get(error_number)
    return os.strerror(error_number) + (f' ({hint})' if hint else '')


def _why_mlock(error_number):
    soft, _ = resource.getrlimit(resource.RLIMIT_MEMLOCK)
    limit = 'unlimited' if soft == resource.RLIM_INFINITY else f'{soft // 1024} KiB'
    hint = {errno.EPERM: 'needs CAP_IPC_LOCK',
            errno.ENOMEM: f'needs CAP_IPC_LOCK or a memlock limit above the process size, '
                          f'RLIMIT_MEMLOCK is {limit}'}.get(error_number)
    return os.strerror(error_number) + (f' ({hint})' if hint else '')


def _request_affinity(cpus):
    try:
        cpus = sorted(cpus)
        os.sched_setaffinity(0, cpus)
    except OSError as error:
        allowed = sorted(os.sched_getaffinity(0))
        return (f'affinity {cpus} refused: {os.strerror(error.errno)} '
                f'(this thread may run on cpus {allowed})')
    except (ValueError, OverflowError, TypeError) as error:  # not cpu numbers, or negative
        return f'affinity {cpus} refused: {error}'
    return None


def _request_memory_lock():
    error_number = _mlockall()
    return f'mlockall refused: {_why_mlock(error_number)}' if error_number else None


def _request_fifo(priority):
    low, high = (os.sched_get_priority_min(os.SCHED_FIFO),
                 os.sched_get_priority_max(os.SCHED_FIFO))
    if not (isinstance(priority, int) and not isinstance(priority, bool)
            and low <= priority <= high):
        return f'SCHED_FIFO {priority!r} refused: the priority must be a whole number {low}..{high}'
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as error:
        return f'SCHED_FIFO {priority} refused: {_why_fifo(error.errno, priority)}'
    return None


def apply_scheduling(fifo_priority=None, lock_memory=False, cpus=None, warn=None):
    """Ask for each of: SCHED_FIFO at ``fifo_priority``, mlockall of current and future
    memory, and the CPUs ``cpus`` (an iterable of cpu numbers); None/False asks nothing.

    Affinity and memory come first, so the thread is pinned and its pages are in before it
    outranks everything else. Each refusal is passed to ``warn`` (default: a line on
    stderr) and listed in the returned Granted, which reads back what the thread has.
    """
    refused = []
    if cpus is not None:
        refused.append(_request_affinity(cpus))
    memory_locked = False
    if lock_memory:
        refused.append(_request_memory_lock())
        memory_locked = refused[-1] is None
    if fifo_priority is not None:
        refused.append(_request_fifo(fifo_priority))
    refused = tuple(line for line in refused if line)
    for line in refused:
        (warn or (lambda text: print(text, file=sys.stderr)))(line)
    policy = os.sched_getscheduler(0)
    return Granted(policy=POLICIES.get(policy, str(policy)),
                   priority=os.sched_getparam(0).sched_priority,
                   affinity=tuple(sorted(os.sched_getaffinity(0))),
                   memory_locked=memory_locked, refused=refused)
