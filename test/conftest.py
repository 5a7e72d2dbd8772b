"""Test isolation and the process harness shared by every test.

DDS must never leave this machine: every process started here (and this one) gets
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a ROS_DOMAIN_ID unique to the test file and,
under pytest-xdist (``make test``), to the worker, so two workers' graphs never meet.
"""
import itertools
import os


# Domain ids 1-100 only: a domain's DDS ports are 7400 + 250 * id + 10 + 2 * participant and
# up, and above id 101 they fall in Linux's ephemeral range (32768-60999), where any socket
# of any process (Fast DDS's own sending sockets among them) may hold one first. The suite
# drew ids up to 200, so about half of its sessions ran there.
DOMAIN_IDS = 100


def _domain_ids():
    """The ROS domains of this process, one after the other: under xdist, those of one worker
    are 1 + the worker's index (gw0, gw1, ...) modulo the number of workers, so two workers
    of a run never share one; each run starts at a slot of its own."""
    if 'SHEARPIEZO_TEST_DOMAIN_ID' in os.environ:
        return itertools.repeat(int(os.environ['SHEARPIEZO_TEST_DOMAIN_ID']))
    worker = os.environ.get('PYTEST_XDIST_WORKER')
    workers = int(os.environ.get('PYTEST_XDIST_WORKER_COUNT', '1')) if worker else 1
    index = int(worker.removeprefix('gw')) if worker else 0
    start = os.getppid() if worker else os.getpid()  # xdist's controller: one per run
    slots = DOMAIN_IDS // workers
    return (1 + ((start + n) % slots) * workers + index for n in itertools.count())


_DOMAINS = _domain_ids()
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['ROS_DOMAIN_ID'] = str(next(_DOMAINS))

import pathlib  # noqa: E402  (the environment must be set before anything loads rclpy)
import sys  # noqa: E402

import pytest  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))  # the harness package

from harness import fastdds_shm  # noqa: E402
from harness.order import FIRST_FILES  # noqa: E402
from harness.processes import ProcessGroup  # noqa: E402

REPO = pathlib.Path(__file__).resolve().parent.parent


def _is_worker(config):
    return hasattr(config, 'workerinput')


def pytest_sessionstart(session):
    if not _is_worker(session.config):  # once, before any worker starts a participant
        session.config.stash[_SHM_BEFORE] = fastdds_shm.snapshot()


def pytest_sessionfinish(session, exitstatus):
    from harness import probe
    probe.shutdown()
    if exitstatus == pytest.ExitCode.NO_TESTS_COLLECTED and session.config.option.markexpr:
        # `make test PYTEST_ARGS=<a live file>`: its fast-tier stage selects nothing there.
        session.exitstatus = pytest.ExitCode.OK
    if not _is_worker(session.config):  # once every worker is gone: no file is still in use
        fastdds_shm.remove_new(session.config.stash.get(_SHM_BEFORE, set()))


# Tiers, by directory: `make check` runs the unit and property tests, which need no installed
# executable and no live graph; the live tier (`-m live`) the rest. Each stage collects only
# its own directories (collecting is ~7 s of imports per worker).
LIVE_DIRECTORIES = ('system', 'package', 'bench')
LIVE_FIXTURES = {'processes', 'probe_node'}
_TIER_OF_MARKEXPR = {'live': True, 'not live': False}


def _in_live_directory(path):
    parts = path.relative_to(REPO / 'test').parts
    return bool(parts) and parts[0] in LIVE_DIRECTORIES


def pytest_ignore_collect(collection_path, config):
    """A stage of one tier does not collect the other tier's test files."""
    live = _TIER_OF_MARKEXPR.get(config.option.markexpr)
    if live is None or not collection_path.is_file() or REPO / 'test' not in \
            collection_path.parents:
        return None
    return True if _in_live_directory(collection_path) != live else None


def pytest_collection_modifyitems(config, items):
    """Mark the live tier; start the slowest files first (harness/order.py)."""
    for item in items:
        if _in_live_directory(item.path):
            item.add_marker(pytest.mark.live)
        elif LIVE_FIXTURES & set(item.fixturenames):
            raise pytest.UsageError(f'{item.nodeid} starts processes: it belongs under one of '
                                    f'test/{{{",".join(LIVE_DIRECTORIES)}}}/')
    items.sort(key=_start_order)


def _start_order(item):
    name = item.path.relative_to(REPO / 'test').as_posix()
    if name in FIRST_FILES:
        return 0, FIRST_FILES.index(name)
    return (1 if item.get_closest_marker('live') else 2), 0


_SHM_BEFORE = pytest.StashKey[set]()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """A failed live test says what its processes were doing: the state of each (before the
    teardown stops them) and its log's last lines. A hang, a deaf node or a crash each look
    different there, which a CI log otherwise cannot tell apart."""
    outcome = yield
    report = outcome.get_result()
    group = getattr(item, 'funcargs', {}).get('processes')
    if report.failed and call.when == 'call' and isinstance(group, ProcessGroup):
        report.sections.append(('the processes at the failure', group.report()))


@pytest.fixture
def processes(tmp_path):
    """Start installed executables as separate processes; all are stopped at teardown."""
    group = ProcessGroup(tmp_path / 'logs')
    yield group
    group.stop_all()


@pytest.fixture(scope='module', autouse=True)
def ros_domain():
    """A ROS domain and a /dev/shm of their own for each test file, so that what one file
    leaves on DDS stays there: seen under load, a worker's probe stopped hearing every node
    started after some test, and every later test of that worker failed, in other files too.
    Fast DDS's shared-memory ports are not per domain (harness.fastdds_shm); where this
    process may not mount (not root), the files share the machine's /dev/shm."""
    from harness import probe
    probe.shutdown()  # the last file's, before its /dev/shm is detached
    if 'shm' not in _ISOLATION:
        _ISOLATION['shm'] = fastdds_shm.private_namespace()
    fastdds_shm.fresh()
    os.environ['ROS_DOMAIN_ID'] = str(next(_DOMAINS))
    return os.environ['ROS_DOMAIN_ID']


_ISOLATION = {}  # 'shm': whether this process's test files each get a /dev/shm


@pytest.fixture
def probe_node(ros_domain):
    """An rclpy node in the test process on the file's domain, spun in a background thread:
    the file's tests share it unless a test killed a process (harness.probe)."""
    from harness import probe
    return probe.node()


@pytest.fixture(scope='module')
def module_probe(ros_domain):
    """``probe_node`` for a module-scoped fixture (a graph the file's tests share) to use
    while it sets up: a later test may be given a new probe."""
    from harness import probe
    return probe.node()


@pytest.fixture
def repo_root():
    return REPO
