"""
Shared pytest fixtures and session set-up of the biped_gait_planner tests.

Helpers: ``test/support/`` (on ``sys.path``: ``import bag_helpers``) holds what only the tests
use (helper processes, bag checks); the top-level ``harness`` package (the work tree is put on
``sys.path`` after the installed packages) holds the node-process helpers that the benchmarks
use too.

Every test process talks DDS on this machine only: the session forces
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, claims a ``ROS_DOMAIN_ID`` and sends ROS logs
to a temporary folder, so a test run never meets a node that ``make run`` (domain 0) or
another test run has started. A domain is claimed with an exclusive lock on
``<tmp>/biped_gait_ros_domains/<id>.lock`` (1..100, tried in random order) and held until
the fixture (or the session) ends: two runs on one machine never share one.

Fixtures
--------
ros_env
    A fresh environment ``dict`` for a subprocess that starts ROS nodes: a copy of
    ``os.environ`` with a ``ROS_DOMAIN_ID`` of its own (claimed, 1..100),
    ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and ``ROS_LOG_DIR`` in the test's
    ``tmp_path``. Pass it as ``subprocess.Popen(..., env=ros_env)``.
ros_env_module
    The same, shared by all tests of one module (for a node started once per module).
ros_isolation
    Applies a ``ros_env`` to this process's ``os.environ`` (with ``monkeypatch``) for
    tests that call ``rclpy.init()`` in-process; returns the dict.
"""

import fcntl
import os
from pathlib import Path
import random
import sys
import tempfile

import pytest

ROOT = Path(__file__).resolve().parents[1]
SUPPORT = ROOT / 'test' / 'support'
if str(SUPPORT) not in sys.path:
    sys.path.insert(0, str(SUPPORT))
if str(ROOT) not in sys.path:
    sys.path.append(str(ROOT))  # for harness/; an installed biped_gait_planner comes first

DISCOVERY_RANGE = 'LOCALHOST'
_DOMAIN_RANGE = (1, 100)
_random = random.SystemRandom()
DOMAIN_LOCKS = Path(tempfile.gettempdir()) / 'biped_gait_ros_domains'
_session_domain = []   # the session's claim (domain_id, lock), held for the process's life


def session_domain() -> int:
    """Return the ROS domain this test process claimed at the start of the session."""
    return _session_domain[0][0]


def claim_domain():
    """
    Return (domain_id, lock): a ROS domain that no other test process here holds.

    The lock is an open file with an exclusive ``flock``; closing it (or the process's end)
    releases the domain.
    """
    DOMAIN_LOCKS.mkdir(exist_ok=True)
    ids = list(range(_DOMAIN_RANGE[0], _DOMAIN_RANGE[1] + 1))
    _random.shuffle(ids)
    for domain_id in ids:
        lock = open(DOMAIN_LOCKS / f'{domain_id}.lock', 'w')
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            lock.close()
            continue
        return domain_id, lock
    raise RuntimeError(f'every ROS domain {_DOMAIN_RANGE[0]}-{_DOMAIN_RANGE[1]} is held by '
                       f'another test process (locks in {DOMAIN_LOCKS})')


def make_ros_env(log_dir, domain_id, base=None):
    """
    Build an isolated ROS environment dictionary.

    Parameters
    ----------
    log_dir : str or os.PathLike
        Folder for ``ROS_LOG_DIR`` (created if missing).
    domain_id : int
        ``ROS_DOMAIN_ID`` (one claimed with :func:`claim_domain`).
    base : dict, optional
        Environment to start from; ``os.environ`` if not given.

    Returns
    -------
    dict
        The environment, with every value a string.

    """
    env = dict(os.environ if base is None else base)
    os.makedirs(log_dir, exist_ok=True)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = DISCOVERY_RANGE
    env['ROS_LOG_DIR'] = str(log_dir)
    env['PYTHONUNBUFFERED'] = '1'
    # Deprecated since Jazzy and in conflict with the discovery range: drop it.
    env.pop('ROS_LOCALHOST_ONLY', None)
    env.pop('ROS_STATIC_PEERS', None)
    return env


@pytest.hookimpl(tryfirst=True)
def pytest_sessionstart(session):
    """
    Compile the core's numba loops once, before the workers start: they load the cache.

    A fresh clone has no cache; without this, every test process and every node the tests
    start would compile the same loops at once (seconds each on a loaded machine).
    """
    if not hasattr(session.config, 'workerinput'):
        from biped_gait_planner.core import kernels
        kernels.warm_up()


def pytest_configure(config):
    """Register the ament markers and isolate this test process from other ROS graphs."""
    config.addinivalue_line('markers', 'linter: a code style check (ament linters)')
    config.addinivalue_line('markers', 'flake8: the ament_flake8 check')
    config.addinivalue_line('markers', 'pep257: the ament_pep257 check')
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = DISCOVERY_RANGE
    os.environ.pop('ROS_LOCALHOST_ONLY', None)
    os.environ.pop('ROS_STATIC_PEERS', None)
    domain_id, lock = claim_domain()
    _session_domain.append((domain_id, lock))
    os.environ['ROS_DOMAIN_ID'] = str(domain_id)
    if not os.environ.get('ROS_LOG_DIR'):
        os.environ['ROS_LOG_DIR'] = tempfile.mkdtemp(prefix='biped_gait_ros_log_')


@pytest.fixture
def ros_env(tmp_path):
    """Return an isolated environment dict for a subprocess that starts ROS nodes."""
    domain_id, lock = claim_domain()
    try:
        yield make_ros_env(tmp_path / 'ros_log', domain_id)
    finally:
        lock.close()


@pytest.fixture(scope='module')
def ros_env_module(tmp_path_factory):
    """Return an isolated environment dict shared by the tests of one module."""
    domain_id, lock = claim_domain()
    try:
        yield make_ros_env(tmp_path_factory.mktemp('ros_log'), domain_id)
    finally:
        lock.close()


@pytest.fixture
def ros_isolation(ros_env, monkeypatch):
    """Apply an isolated ROS environment to this process (for in-process rclpy)."""
    for name in ('ROS_LOCALHOST_ONLY', 'ROS_STATIC_PEERS'):
        monkeypatch.delenv(name, raising=False)
    for name in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_LOG_DIR'):
        monkeypatch.setenv(name, ros_env[name])
    return ros_env
