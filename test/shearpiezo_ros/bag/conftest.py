import pathlib
import shutil

import pytest

from harness.synthetic_bags import recorded_bag  # noqa: F401  (a fixture)
from harness.synthetic_bags import simulate, write_bag


@pytest.fixture(scope='module')
def copied_bag(tmp_path_factory):
    """``copied_bag(tmp_path, samples, changes, chunk_compression)``: the bag
    ``write_bag`` writes of a run of ``samples`` following ``changes``, as ``tmp_path``/run
    for the test to read or damage. Each is written once per module (message by message,
    the slow part) and copied for every test."""
    written = {}

    def copy(tmp_path, samples, changes, chunk_compression):
        key = samples, repr(changes), chunk_compression
        if key not in written:
            v_s, commands = simulate(samples, changes)
            written[key] = write_bag(tmp_path_factory.mktemp(chunk_compression) / 'run', v_s,
                                     commands, changes, chunk_compression=chunk_compression)
        return pathlib.Path(shutil.copytree(written[key], tmp_path / 'run'))
    return copy
