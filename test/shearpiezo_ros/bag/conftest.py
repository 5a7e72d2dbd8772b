import pathlib
import sys

import pytest

sys.path.insert(0, str(pathlib.Path(__file__).parent))  # synthetic_bags
from synthetic_bags import CHANGES, simulate, write_bag  # noqa: E402


@pytest.fixture
def recorded_bag(tmp_path):
    """A 2000-sample MCAP bag with gain, enable and tuning changes mid-run."""
    v_s, commands = simulate(2000, CHANGES)
    return write_bag(tmp_path / 'run', v_s, commands, CHANGES)
