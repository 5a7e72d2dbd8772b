"""Atomic file replacement: write a temporary file next to the target, then os.replace."""
import os
import pathlib
import tempfile


def write_atomic(path, write, binary=True):
    """Call ``write(fileobj)`` on a temporary file and move it over ``path`` when it succeeds.

    A failure (exception, crash) never leaves a partial ``path``: the old file, if any, stays.
    The new file gets mode 0644 (mkstemp would leave 0600).
    """
    path = pathlib.Path(path)
    fd, tmp = tempfile.mkstemp(prefix=path.name + '.', suffix='.tmp', dir=path.parent)
    try:
        os.fchmod(fd, 0o644)
        with os.fdopen(fd, 'wb' if binary else 'w') as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise
