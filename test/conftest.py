"""
Shared pytest fixtures and session set-up of the biped_gait_planner tests.

Helpers: ``test/support/`` (on ``sys.path``: ``import bag_helpers``) holds what only the tests
use (helper processes, bag checks); the top-level ``harness`` package (the work tree is put on
``sys.path`` after the installed packages) holds the node-process helpers that the benchmarks
use too.

Every test process talks DDS on this machine only: the session forces
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, picks a random ``ROS_DOMAIN_ID`` and
sends ROS logs to a temporary folder, so a test run never meets a node that
``make run`` (or another test run) has started.

Fixtures
--------
ros_env
    A fresh environment ``dict`` for a subprocess that starts ROS nodes: a copy of
    ``os.environ`` with its own random ``ROS_DOMAIN_ID`` (1..100),
    ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and ``ROS_LOG_DIR`` in the test's
    ``tmp_path``. Pass it as ``subprocess.Popen(..., env=ros_env)``.
ros_env_module
    The same, shared by all tests of one module (for a node started once per module).
ros_isolation
    Applies a ``ros_env`` to this process's ``os.environ`` (with ``monkeypatch``) for
    tests that call ``rclpy.init()`` in-process; returns the dict.
"""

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


def make_ros_env(log_dir, domain_id=None, base=None):
    """
    Build an isolated ROS environment dictionary.

    Parameters
    ----------
    log_dir : str or os.PathLike
        Folder for ``ROS_LOG_DIR`` (created if missing).
    domain_id : int, optional
        ``ROS_DOMAIN_ID``; random in 1..100 if not given.
    base : dict, optional
        Environment to start from; ``os.environ`` if not given.

    Returns
    -------
    dict
        The environment, with every value a string.

    """
    env = dict(os.environ if base is None else base)
    if domain_id is None:
        domain_id = _random.randint(*_DOMAIN_RANGE)
    os.makedirs(log_dir, exist_ok=True)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = DISCOVERY_RANGE
    env['ROS_LOG_DIR'] = str(log_dir)
    env['PYTHONUNBUFFERED'] = '1'
    # Deprecated since Jazzy and in conflict with the discovery range: drop it.
    env.pop('ROS_LOCALHOST_ONLY', None)
    env.pop('ROS_STATIC_PEERS', None)
    return env


def pytest_configure(config):
    """Register the ament markers and isolate this test process from other ROS graphs."""
    config.addinivalue_line('markers', 'linter: a code style check (ament linters)')
    config.addinivalue_line('markers', 'flake8: the ament_flake8 check')
    config.addinivalue_line('markers', 'pep257: the ament_pep257 check')
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = DISCOVERY_RANGE
    os.environ.pop('ROS_LOCALHOST_ONLY', None)
    os.environ.pop('ROS_STATIC_PEERS', None)
    os.environ['ROS_DOMAIN_ID'] = str(_random.randint(*_DOMAIN_RANGE))
    if not os.environ.get('ROS_LOG_DIR'):
        os.environ['ROS_LOG_DIR'] = tempfile.mkdtemp(prefix='biped_gait_ros_log_')


@pytest.fixture
def ros_env(tmp_path):
    """Return an isolated environment dict for a subprocess that starts ROS nodes."""
    return make_ros_env(tmp_path / 'ros_log')


@pytest.fixture(scope='module')
def ros_env_module(tmp_path_factory):
    """Return an isolated environment dict shared by the tests of one module."""
    return make_ros_env(tmp_path_factory.mktemp('ros_log'))


@pytest.fixture
def ros_isolation(ros_env, monkeypatch):
    """Apply an isolated ROS environment to this process (for in-process rclpy)."""
    for name in ('ROS_LOCALHOST_ONLY', 'ROS_STATIC_PEERS'):
        monkeypatch.delenv(name, raising=False)
    for name in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_LOG_DIR'):
        monkeypatch.setenv(name, ros_env[name])
    return ros_env
