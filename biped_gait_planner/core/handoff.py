"""
Points of the ``~/trajectory`` hand-off to ros2_control (numpy only).

joint_trajectory_controller interpolates between consecutive JointTrajectory points with a
cubic Hermite polynomial when the points carry positions and velocities, and with a quintic
when they carry accelerations too. :func:`trajectory_points` places the points so that both
reproduce the planned joint angles on the 1 kHz grid: the cubic within
``cubic_tolerance_rad`` (1e-3 rad) and the quintic within ``tolerance_rad`` (1e-4 rad).
It starts from a uniform grid and halves every interval whose interpolation error on the
check grid is too large, until none is.

The two interpolants are evaluated here in closed form, vectorised over every candidate
interval at once: scipy's ``BPoly.from_derivatives`` builds the quintic one interval at a time
in Python (tried: 0.97 s instead of 0.13 s for a 100-step walk). test_handoff checks both
formulas against ``CubicHermiteSpline`` and ``BPoly.from_derivatives``.
"""

from dataclasses import dataclass
import math

import numpy as np

from .errors import ParameterError

# Check-grid samples processed at once (bounds memory on very long walks).
_CHUNK = 16384
# Tolerance actually aimed at, to stay clear of the bound on a shifted grid.
_MARGIN = 0.9


@dataclass(frozen=True)
class TrajectoryPoints:
    """
    Points of a JointTrajectory, with the interpolation errors they achieve.

    Attributes
    ----------
    times_s : numpy.ndarray
        (m,) point times from the walk start, strictly increasing, first 0, last the duration.
    positions, velocities, accelerations : numpy.ndarray
        (m, j) joint values in ``joint_names`` order (rad, rad/s, rad/s^2).
    efforts : numpy.ndarray
        (m, j) the joints' feedforward torques at the points (N m; ``Samples.joint_effort``).
    joint_names : tuple
        The plan's joints (``plan.joint_names``): the six of a sagittal walk, the twelve of a 3D
        one (``walk.lateral``).
    cubic_error_rad, quintic_error_rad : float
        Largest joint error of cubic Hermite (positions and velocities) and quintic
        (positions, velocities, accelerations) interpolation over the check grid.
    check_rate_hz : float
        Rate of the check grid (samples k / rate from the walk start, and the end).

    """

    times_s: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    efforts: np.ndarray
    joint_names: tuple
    cubic_error_rad: float
    quintic_error_rad: float
    check_rate_hz: float

    @property
    def t_s(self):
        """Return the point times (alias of ``times_s``)."""
        return self.times_s

    def __len__(self):
        """Return the number of points."""
        return len(self.times_s)


def hermite_cubic(s, h, p0, v0, p1, v1):
    """
    Evaluate cubic Hermite interpolation at normalised times.

    Parameters
    ----------
    s : numpy.ndarray
        (n, 1) normalised times in [0, 1].
    h : numpy.ndarray
        (n, 1) interval lengths (s).
    p0, v0, p1, v1 : numpy.ndarray
        (n, k) positions and velocities at both ends.

    Returns
    -------
    numpy.ndarray
        (n, k) interpolated positions.

    """
    s2 = s * s
    s3 = s2 * s
    return ((2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * h * v0
            + (3 * s2 - 2 * s3) * p1 + (s3 - s2) * h * v1)


def hermite_quintic(s, h, p0, v0, a0, p1, v1, a1):
    """
    Evaluate quintic Hermite interpolation (positions, velocities, accelerations).

    Parameters
    ----------
    s : numpy.ndarray
        (n, 1) normalised times in [0, 1].
    h : numpy.ndarray
        (n, 1) interval lengths (s).
    p0, v0, a0, p1, v1, a1 : numpy.ndarray
        (n, k) positions, velocities and accelerations at both ends.

    Returns
    -------
    numpy.ndarray
        (n, k) interpolated positions.

    """
    s2 = s * s
    s3 = s2 * s
    s4 = s3 * s
    s5 = s4 * s
    h2 = h * h
    return ((1 - 10 * s3 + 15 * s4 - 6 * s5) * p0
            + (s - 6 * s3 + 8 * s4 - 3 * s5) * h * v0
            + (0.5 * s2 - 1.5 * s3 + 1.5 * s4 - 0.5 * s5) * h2 * a0
            + (0.5 * s3 - s4 + 0.5 * s5) * h2 * a1
            + (-4 * s3 + 7 * s4 - 3 * s5) * h * v1
            + (10 * s3 - 15 * s4 + 6 * s5) * p1)


def _errors(t, q, v, a, lo, hi):
    """Return the max cubic and quintic error over the grid of each interval [lo, hi]."""
    counts = hi - lo + 1
    offsets = np.concatenate(([0], np.cumsum(counts)[:-1]))
    seg = np.repeat(np.arange(len(lo)), counts)
    k = lo[seg] + np.arange(int(counts.sum())) - offsets[seg]
    i0, i1 = lo[seg], hi[seg]
    h = (t[i1] - t[i0])[:, None]
    s = (t[k] - t[i0])[:, None] / h
    target = q[k]
    cubic = np.abs(hermite_cubic(s, h, q[i0], v[i0], q[i1], v[i1]) - target).max(axis=1)
    quintic = np.abs(hermite_quintic(s, h, q[i0], v[i0], a[i0], q[i1], v[i1], a[i1])
                     - target).max(axis=1)
    return np.maximum.reduceat(cubic, offsets), np.maximum.reduceat(quintic, offsets)


def _refine(t, q, v, a, first_spacing, cubic_tol, quintic_tol):
    """Return grid indices of the points of one chunk and its largest errors."""
    n = len(t)
    idx = np.unique(np.append(np.arange(0, n, first_spacing), n - 1))
    lo, hi = idx[:-1], idx[1:]
    cubic, quintic = _errors(t, q, v, a, lo, hi)
    while True:
        bad = ((cubic > cubic_tol) | (quintic > quintic_tol)) & (hi - lo > 1)
        if not bad.any():
            break
        mid = (lo[bad] + hi[bad]) // 2
        new_lo = np.concatenate((lo[bad], mid))
        new_hi = np.concatenate((mid, hi[bad]))
        new_cubic, new_quintic = _errors(t, q, v, a, new_lo, new_hi)
        lo = np.concatenate((lo[~bad], new_lo))
        hi = np.concatenate((hi[~bad], new_hi))
        cubic = np.concatenate((cubic[~bad], new_cubic))
        quintic = np.concatenate((quintic[~bad], new_quintic))
        order = np.argsort(lo, kind='stable')
        lo, hi, cubic, quintic = lo[order], hi[order], cubic[order], quintic[order]
    return np.append(lo, hi[-1]), float(cubic.max()), float(quintic.max())


def trajectory_points(plan, tolerance_rad=1e-4, quintic=True, cubic_tolerance_rad=1e-3,
                      check_rate_hz=1000.0, first_spacing_s=0.1):
    """
    Choose the JointTrajectory points of a plan for the ros2_control hand-off.

    Parameters
    ----------
    plan : WalkPlan
        The planned walk (``plan.sample(t)`` gives the joint angles and their derivatives).
    tolerance_rad : float
        Largest joint error allowed for quintic interpolation (``quintic=True``), or for
        cubic Hermite interpolation (``quintic=False``).
    quintic : bool
        True: the points must hold both bounds, quintic within ``tolerance_rad`` and cubic
        Hermite within ``cubic_tolerance_rad``. False: cubic Hermite within ``tolerance_rad``.
    cubic_tolerance_rad : float
        Largest joint error of cubic Hermite interpolation when ``quintic`` is True.
    check_rate_hz : float
        Rate of the grid on which the errors are measured.
    first_spacing_s : float
        Spacing of the uniform grid the refinement starts from.

    Returns
    -------
    TrajectoryPoints
        Point times, positions, velocities and accelerations, with the errors achieved.

    Raises
    ------
    ParameterError
        When a tolerance, the rate or the spacing is not a positive finite number.

    """
    for name, value in (('tolerance_rad', tolerance_rad),
                        ('cubic_tolerance_rad', cubic_tolerance_rad),
                        ('check_rate_hz', check_rate_hz),
                        ('first_spacing_s', first_spacing_s)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ParameterError(name, value, 'must be a finite number > 0')
    if quintic:
        cubic_tol, quintic_tol = cubic_tolerance_rad, tolerance_rad
    else:
        cubic_tol, quintic_tol = tolerance_rad, math.inf
    cubic_tol *= _MARGIN
    quintic_tol *= _MARGIN
    duration = float(plan.duration_s)
    count = int(math.floor(duration * check_rate_hz + 1e-9)) + 1
    grid = np.arange(count) / check_rate_hz
    if duration - grid[-1] > 1e-9:
        grid = np.append(grid, duration)
    spacing = max(1, int(round(first_spacing_s * check_rate_hz)))
    chunk = max(_CHUNK // spacing, 1) * spacing
    times, pos, vel, acc = [], [], [], []
    worst_cubic = worst_quintic = 0.0
    if len(grid) < 2:
        grid = np.array([0.0, max(duration, 1.0 / check_rate_hz)])
    for start in range(0, len(grid) - 1, chunk):
        t = grid[start:start + chunk + 1]
        s = plan.sample(t, efforts=False)   # efforts only at the points chosen
        q, v, a = s.joint_position, s.joint_velocity, s.joint_acceleration
        idx, e_cubic, e_quintic = _refine(t, q, v, a, spacing, cubic_tol, quintic_tol)
        worst_cubic = max(worst_cubic, e_cubic)
        worst_quintic = max(worst_quintic, e_quintic)
        keep = idx if not times else idx[1:]  # the first point is the previous chunk's last
        times.append(t[keep])
        pos.append(q[keep])
        vel.append(v[keep])
        acc.append(a[keep])
    arrays = [np.concatenate(x) for x in (times, pos, vel, acc)]
    arrays.append(plan.sample(arrays[0]).joint_effort)
    for x in arrays:
        x.setflags(write=False)
    return TrajectoryPoints(times_s=arrays[0], positions=arrays[1], velocities=arrays[2],
                            accelerations=arrays[3], efforts=arrays[4],
                            joint_names=tuple(plan.joint_names),
                            cubic_error_rad=worst_cubic, quintic_error_rad=worst_quintic,
                            check_rate_hz=float(check_rate_hz))
