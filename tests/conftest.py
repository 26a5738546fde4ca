"""Shared test configuration: paths of the checkout and ROS 2 isolation.

Every test session keeps DDS discovery on this machine
(``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` unless the caller set it) and gets
a ROS domain of its own; tests that start ROS participants take the
``ros_domain_id`` fixture (in-process nodes) or the ``ros_env`` fixture
(subprocesses), which give each test a further domain, so that concurrent test
runs and consecutive tests do not see each other's topics.

Tests marked ``ros`` are skipped when ``rclpy`` is not importable, with the
reason given; with ``ROVER_REQUIRE_ROS=1`` (set by ``scripts/test.sh``) they
fail instead, so that a broken environment cannot pass as skips.

The fixtures ``installed`` (the colcon-installed executables, started as
``ros2 run`` starts them) and ``graph_client`` (the test's own rclpy node) are
built on ``tests/ros_helpers.py``, which the test files import too.

Nothing here imports ``rclpy``: the core tests run with a plain interpreter.
"""

import importlib.util
import itertools
import os
import shutil
import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
"""Root of the checkout."""

PACKAGES = ('rover_model', 'rover_traction', 'rover_msgs_py', 'rover_nodes')
"""The four ament_python packages, each a top-level folder of the checkout."""

ROS_WS = REPO_ROOT / 'ros_ws'
"""The colcon workspace; ``ros_ws/src/<pkg>`` link to the package folders."""

VENV = REPO_ROOT / '.venv'
"""The virtual environment made by ``scripts/setup.sh``."""

ROS_DOMAIN_ID_MIN = 1
ROS_DOMAIN_ID_MAX = 101
"""Domain IDs handed out (inclusive); 0, the default domain, is never used."""

_DOMAIN_COUNT = ROS_DOMAIN_ID_MAX - ROS_DOMAIN_ID_MIN + 1
# Spread sessions over the range by process id; tests count on from there.
_DOMAIN_BASE = (os.getpid() * 31) % _DOMAIN_COUNT
_domain_counter = itertools.count(1)

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', str(ROS_DOMAIN_ID_MIN + _DOMAIN_BASE))

# The working tree's packages come first, whatever interpreter runs the tests; then the tests' own helpers
# (ros_helpers), which importlib mode does not put on the path.
for _root in reversed([str(REPO_ROOT / pkg) for pkg in PACKAGES] + [str(Path(__file__).resolve().parent)]):
    if _root not in sys.path:
        sys.path.insert(0, _root)


def next_ros_domain_id():
    """Return a ROS domain ID not yet handed out in this session.

    Returns
    -------
    int
        In ``ROS_DOMAIN_ID_MIN..ROS_DOMAIN_ID_MAX``, never the session's own
        domain, and distinct from the previous ``_DOMAIN_COUNT - 2`` calls.
    """
    step = 1 + (next(_domain_counter) - 1) % (_DOMAIN_COUNT - 1)
    return ROS_DOMAIN_ID_MIN + (_DOMAIN_BASE + step) % _DOMAIN_COUNT


def ros_required():
    """Return whether missing ROS tools must fail tests rather than skip them."""
    return os.environ.get('ROVER_REQUIRE_ROS', '') not in ('', '0')


def _unavailable(reason):
    if ros_required():
        pytest.fail(f'{reason} (ROVER_REQUIRE_ROS is set, so this fails instead of skipping)')
    pytest.skip(reason)


def pytest_runtest_setup(item):
    """Skip (or fail) ``ros`` tests when ``rclpy`` cannot be imported."""
    if item.get_closest_marker('ros') is not None and importlib.util.find_spec('rclpy') is None:
        _unavailable(
            f'rclpy is not importable by {sys.executable}; '
            'run the tests with ./scripts/test.sh (the venv has ROS 2 Jazzy)')


@pytest.fixture(scope='session')
def repo_root():
    """Root of the checkout, as a `pathlib.Path`."""
    return REPO_ROOT


@pytest.fixture(scope='session')
def unavailable():
    """Callable ``unavailable(reason)``: skip the test, or fail it under ROVER_REQUIRE_ROS."""
    return _unavailable


@pytest.fixture(scope='session')
def colcon_exe():
    """Path of the colcon executable: the venv's, else the one on PATH."""
    for candidate in (Path(sys.executable).parent / 'colcon', VENV / 'bin' / 'colcon'):
        if candidate.is_file() and os.access(candidate, os.X_OK):
            return str(candidate)
    found = shutil.which('colcon')
    if found is None:
        _unavailable('colcon is not installed; ./scripts/setup.sh installs it into .venv')
    return found


@pytest.fixture(scope='session')
def ros_ws_install():
    """``ros_ws/install`` as built by ``scripts/setup.sh`` (skip or fail if absent)."""
    install = ROS_WS / 'install'
    if not (install / 'setup.bash').is_file():
        _unavailable(f'{install}/setup.bash does not exist; ./scripts/setup.sh builds ros_ws')
    return install


@pytest.fixture
def ros_domain_id(monkeypatch):
    """A ROS domain ID for this test alone, also set in ``os.environ``.

    For tests that create ROS nodes in the test process: ``rclpy.init()`` reads
    ``ROS_DOMAIN_ID`` from the environment, which this fixture sets (with
    ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) until the test ends.

    Returns
    -------
    int
        In ``ROS_DOMAIN_ID_MIN..ROS_DOMAIN_ID_MAX``.
    """
    domain_id = next_ros_domain_id()
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain_id))
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.delenv('ROS_STATIC_PEERS', raising=False)
    monkeypatch.delenv('ROS_LOCALHOST_ONLY', raising=False)
    return domain_id


@pytest.fixture
def ros_env(ros_domain_id):
    """Environment for a ROS 2 subprocess of this test, as a new `dict`.

    A copy of ``os.environ`` with ``ROS_DOMAIN_ID`` (this test's own domain, see
    `ros_domain_id`), ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, the venv's
    ``bin`` first on ``PATH`` and ``VIRTUAL_ENV``, ``AMENT_PREFIX_PATH`` with the
    ``ros_ws/install/<pkg>`` prefixes and the venv (so that
    ``ament_index_python`` finds the packages and their share files, as after
    sourcing ``install/setup.bash``), and the package roots on ``PYTHONPATH``.
    Start children with ``sys.executable`` and ``env=ros_env``.
    """
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(ros_domain_id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    if (VENV / 'bin').is_dir():
        env['VIRTUAL_ENV'] = str(VENV)
        env['PATH'] = os.pathsep.join([str(VENV / 'bin'), env.get('PATH', '')])
    prefixes = [str(ROS_WS / 'install' / pkg) for pkg in PACKAGES
                if (ROS_WS / 'install' / pkg).is_dir()]
    if (VENV / 'share' / 'ament_index').is_dir():
        prefixes.append(str(VENV))
    prefixes += [p for p in env.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    env['AMENT_PREFIX_PATH'] = os.pathsep.join(dict.fromkeys(prefixes))
    python_path = [str(REPO_ROOT / pkg) for pkg in PACKAGES]
    python_path += [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p]
    env['PYTHONPATH'] = os.pathsep.join(dict.fromkeys(python_path))
    return env


@pytest.fixture
def installed(ros_env, ros_ws_install, tmp_path):
    """The colcon-installed executables, started as ``ros2 run`` starts them, in this test's ROS domain.

    A `ros_helpers.InstalledProcesses`: ``installed.run(package, executable, *args)`` starts one and returns
    its `subprocess.Popen` (with ``log()``); ``installed.node(package, executable)`` gives a callable
    ``start(*ros_args)``.  The processes work in ``tmp_path`` and write their output there.  Every process
    still running at teardown is stopped (SIGINT, then SIGKILL).
    """
    from ros_helpers import InstalledProcesses

    processes = InstalledProcesses(ros_env, ros_ws_install, tmp_path)
    yield processes
    processes.kill_all()


@pytest.fixture
def graph_client(ros_env):
    """Callable ``graph_client(cls, *args, **kwargs) -> cls(domain_id, *args, **kwargs)``, closed after the test.

    ``cls`` is `ros_helpers.GraphClient` or a subclass; ``domain_id`` is the domain of ``ros_env``, so the
    client sees the processes started with it (``installed``).
    """
    clients = []

    def make(cls, *args, **kwargs):
        client = cls(int(ros_env['ROS_DOMAIN_ID']), *args, **kwargs)
        clients.append(client)
        return client

    yield make
    for client in reversed(clients):
        client.close()

