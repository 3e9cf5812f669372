"""Shared pieces of the benchmarks (not a bench module itself: no ``run()``)."""

import os
from pathlib import Path
import random

import numpy as np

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


def grid_figures(planned_ns, at_ns, period_ns, t0_ns, t1_ns, on_time_ns=1_000_000):
    """
    Return the figures of events planned on a fixed grid, measured where they arrive.

    Parameters
    ----------
    planned_ns, at_ns : sequence of int
        Each event's planned time (a sample's header stamp, a timer's slot) and the time it
        arrived (received, called), in ns of one clock.
    period_ns : int
        The grid's period; its phase is that of most planned times (events off that phase
        are counted as ``off_grid``, not as received).
    t0_ns, t1_ns : int
        The window: the grid points in ``[t0_ns, t1_ns)`` are due, whether they arrived or not.
    on_time_ns : int
        An event is on time when it arrived at most this long after its planned time.

    Returns
    -------
    dict
        ``due``; ``received`` (distinct due points that arrived); ``never_received``;
        ``on_time_ratio`` (due points that arrived on time over all due points: a lost one
        counts against it); ``duplicates``; ``off_grid``; ``p50/p99/max_lag_ms`` over the
        received points (their first arrival).

    """
    planned = np.asarray(planned_ns, dtype=np.int64)
    at = np.asarray(at_ns, dtype=np.int64)
    period = int(period_ns)
    phases, counts = np.unique(np.mod(planned, period), return_counts=True)
    phase = int(phases[np.argmax(counts)]) if len(phases) else 0
    first = -(-(t0_ns - phase) // period)   # the first grid index at or after t0
    stop = -(-(t1_ns - phase) // period)    # the first at or after t1
    due = int(stop - first)
    inside = (planned >= t0_ns) & (planned < t1_ns)
    on_grid = np.mod(planned - phase, period) == 0
    planned, at_in, off_grid = planned[inside & on_grid], at[inside & on_grid], int(
        np.count_nonzero(inside & ~on_grid))
    points, index = np.unique(planned, return_index=True)  # first arrival of each point
    lag = (at_in[index] - points) * 1e-6
    on_time = int(np.count_nonzero(lag <= on_time_ns * 1e-6))
    none = np.zeros(1)
    return {
        'due': due,
        'received': int(len(points)),
        'never_received': due - int(len(points)),
        'on_time_ratio': on_time / due if due else 0.0,
        'duplicates': int(len(planned) - len(points)),
        'off_grid': off_grid,
        'p50_lag_ms': float(np.percentile(lag if len(lag) else none, 50)),
        'p99_lag_ms': float(np.percentile(lag if len(lag) else none, 99)),
        'max_lag_ms': float((lag if len(lag) else none).max()),
    }
