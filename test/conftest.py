"""Test isolation and the process harness shared by every test.

DDS must never leave this machine: every process started here (and this one) gets
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a ROS_DOMAIN_ID unique to the test session.
"""
import os

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['ROS_DOMAIN_ID'] = os.environ.get(
    'SHEARPIEZO_TEST_DOMAIN_ID', str(1 + os.getpid() % 200))

import pathlib  # noqa: E402  (the environment must be set before anything loads rclpy)
import sys  # noqa: E402

import pytest  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))  # the harness package

from harness import fastdds_shm  # noqa: E402
from harness.processes import ProcessGroup  # noqa: E402

REPO = pathlib.Path(__file__).resolve().parent.parent


def pytest_sessionstart(session):
    session.config.stash[_SHM_BEFORE] = fastdds_shm.snapshot()


def pytest_sessionfinish(session):
    from harness import probe
    probe.shutdown()
    fastdds_shm.remove_new(session.config.stash.get(_SHM_BEFORE, set()))


_SHM_BEFORE = pytest.StashKey[set]()


@pytest.fixture
def processes(tmp_path):
    """Start installed executables as separate processes; all are stopped at teardown."""
    group = ProcessGroup(tmp_path / 'logs')
    yield group
    group.stop_all()


@pytest.fixture(scope='session')
def probe_node():
    """An rclpy node in the test process, spun in a background thread."""
    from harness import probe
    return probe.node()


@pytest.fixture
def repo_root():
    return REPO
