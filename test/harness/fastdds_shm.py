"""Fast DDS shared-memory files: killed processes leave /dev/shm/fastdds_* behind."""
import ctypes
import os
import pathlib

SHM = pathlib.Path('/dev/shm')
PATTERNS = ('fastdds_*', 'fastrtps_*', 'sem.fastdds_*', 'sem.fastrtps_*')


def snapshot():
    """Names of the Fast DDS files present now."""
    return {p.name for pattern in PATTERNS for p in SHM.glob(pattern)}


def _mapped_by_live_process():
    mapped = set()
    for maps in pathlib.Path('/proc').glob('[0-9]*/maps'):
        try:
            text = maps.read_text()
        except OSError:  # the process exited meanwhile, or is not ours to read
            continue
        mapped.update(line.rsplit('/', 1)[-1] for line in text.splitlines() if '/dev/shm/' in line)
    return mapped


def remove_new(before):
    """Remove the Fast DDS files created since ``before`` that no live process maps."""
    in_use = _mapped_by_live_process()
    removed = 0
    for name in snapshot() - before - in_use:
        try:
            os.unlink(SHM / name)
            removed += 1
        except FileNotFoundError:
            pass
    return removed


# Fast DDS numbers the shared-memory ports of participants' discovery traffic from 7000 up,
# in /dev/shm, whatever their ROS domain: a domain of its own per test file does not keep two
# files (on two workers at once, or one after another) off each other's ports. Seen in the
# suite: a `shearpiezo param` process printed "Failed init_port fastrtps_port7002:
# open_and_lock_file failed"; in another run a long-lived node answered no new process for
# 50 s, which such a port fits (not shown).
_CLONE_NEWNS = 0x00020000
_MS_REC, _MS_PRIVATE = 0x4000, 1 << 18
_MNT_DETACH = 2
_namespace = {}  # 'libc' once private_namespace() succeeded; 'mounted' once fresh() mounted


def _call(function, *args):
    if function(*args) != 0:
        raise OSError(ctypes.get_errno(), os.strerror(ctypes.get_errno()))


def private_namespace():
    """Give this thread (it runs the tests) and what it starts a mount namespace of its own,
    its mounts not shared with the machine's; returns False where that is not allowed (not
    root): the processes then share the machine's /dev/shm as before."""
    libc = ctypes.CDLL(None, use_errno=True)
    try:
        _call(libc.unshare, _CLONE_NEWNS)
        _call(libc.mount, b'none', b'/', None, _MS_REC | _MS_PRIVATE, None)
    except OSError:
        return False
    _namespace['libc'] = libc
    return True


def fresh():
    """An empty /dev/shm for this thread and what it starts from now on: the last one this
    module mounted is detached (a process still mapping its files keeps them until it ends).
    Does nothing outside :func:`private_namespace`."""
    libc = _namespace.get('libc')
    if libc is None:
        return
    if _namespace.get('mounted'):
        _call(libc.umount2, bytes(SHM), _MNT_DETACH)
    _call(libc.mount, b'tmpfs', bytes(SHM), b'tmpfs', 0, b'mode=1777')
    _namespace['mounted'] = True
