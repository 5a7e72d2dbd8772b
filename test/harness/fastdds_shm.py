"""Fast DDS shared-memory files: killed processes leave /dev/shm/fastdds_* behind."""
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
