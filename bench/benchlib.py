"""Shared pieces of the benchmarks (not a bench module itself: no ``run()``)."""

import os
from pathlib import Path
import random

ROOT = Path(__file__).resolve().parents[1]


def isolated_env(tmp, domains=(101, 232)):
    """
    Return the environment of a node started by a benchmark.

    DDS stays on this machine on a random ROS_DOMAIN_ID from ``domains``, logs go to ``tmp``,
    and the package is importable from the work tree.
    """
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(random.SystemRandom().randint(*domains))
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_LOG_DIR'] = str(Path(tmp) / 'log')
    env['PYTHONPATH'] = os.pathsep.join(filter(None, [str(ROOT), env.get('PYTHONPATH')]))
    env.pop('ROS_LOCALHOST_ONLY', None)
    return env
