"""
Turning in place: the footholds that turn a standing robot to a heading, soles kept apart.

A turn keeps the feet ``leg.hip_width_m`` apart across the pelvis, each foot's centre on the
circle of radius hip_width / 2 about the pelvis point. The swings alternate feet; each turns
its foot a share ``delta`` further than the other foot stands (so the feet stand at most
``delta`` apart in heading), until both face the goal heading. ``delta`` is the largest
turn of at most ``step.max_turn_rad`` that keeps the soles ``foot.min_gap_m`` apart: turned
about the pelvis, a foot's inner heel (or toe) corner swings towards the other foot.

A foot is a rectangle ``heel_length_m`` behind and ``toe_length_m`` ahead of its ankle and
``width_m`` wide; a pose is (x, y, yaw). :func:`sole_gap_m` is the distance between two.
"""

from dataclasses import replace
import math
from typing import List, Sequence, Tuple

import numpy as np
import numpy.typing as npt

from .errors import ParameterError
from .params import GaitParams
from .step import Foothold

#: A foot's pose: x (m), y (m), heading (rad).
Pose = Tuple[float, float, float]
#: The sole's size: (heel length, toe length, width) (m).
Sole = Tuple[float, float, float]
#: Bisection steps of the largest turn that keeps the gap (2^-40 of max_turn_rad).
_BISECTIONS = 40


def sole_corners(pose: Pose, sole: Sole) -> List[Tuple[float, float]]:
    """Return the four corners (x, y) of a sole at ``pose``, counter-clockwise."""
    x, y, yaw = pose
    heel, toe, width = sole
    c, s = math.cos(yaw), math.sin(yaw)
    half = 0.5 * width
    return [(x + c * a - s * b, y + s * a + c * b)
            for a, b in ((-heel, -half), (toe, -half), (toe, half), (-heel, half))]


def _corner_arrays(poses: npt.NDArray[np.float64], sole: Sole) -> npt.NDArray[np.float64]:
    """Return the corners (n, 4, 2) of soles at ``poses`` (n, 3), counter-clockwise."""
    heel, toe, width = sole
    along = np.array([-heel, toe, toe, -heel])
    across = 0.5 * width * np.array([-1.0, -1.0, 1.0, 1.0])
    c, s = np.cos(poses[:, 2:3]), np.sin(poses[:, 2:3])
    return np.stack([poses[:, 0:1] + c * along - s * across,
                     poses[:, 1:2] + s * along + c * across], axis=-1)


def _any_inside(points: npt.NDArray[np.float64],
                polygons: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
    """Return per row whether a point of ``points`` (n, m, 2) is inside its polygon (n, 4, 2)."""
    a, b = polygons[:, None, :, :], np.roll(polygons, -1, axis=1)[:, None, :, :]
    p = points[:, :, None, :]
    cross = (b[..., 0] - a[..., 0]) * (p[..., 1] - a[..., 1]) \
        - (b[..., 1] - a[..., 1]) * (p[..., 0] - a[..., 0])
    inside: npt.NDArray[np.bool_] = np.any(np.all(cross >= 0.0, axis=2), axis=1)
    return inside


def _nearest_edge_m(points: npt.NDArray[np.float64],
                    polygons: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Return per row the least distance from ``points`` (n, m, 2) to its polygon's edges."""
    a, b = polygons[:, None, :, :], np.roll(polygons, -1, axis=1)[:, None, :, :]
    p = points[:, :, None, :]
    d = b - a
    length2 = np.sum(d * d, axis=-1)
    along = np.sum((p - a) * d, axis=-1) / np.where(length2 > 0.0, length2, 1.0)
    u = np.clip(along, 0.0, 1.0)[..., None]
    gap: npt.NDArray[np.float64] = np.linalg.norm(p - a - u * d, axis=-1).min(axis=(1, 2))
    return gap


def sole_gaps_m(poses: npt.NDArray[np.float64], other: Pose,
                sole: Sole) -> npt.NDArray[np.float64]:
    """Return the distance of the sole at each of ``poses`` (n, 3) to the one at ``other``."""
    mine = _corner_arrays(np.asarray(poses, dtype=float).reshape(-1, 3), sole)
    theirs = np.broadcast_to(_corner_arrays(np.array([other], dtype=float), sole), mine.shape)
    gap = np.minimum(_nearest_edge_m(mine, theirs), _nearest_edge_m(theirs, mine))
    return np.where(_any_inside(mine, theirs) | _any_inside(theirs, mine), 0.0, gap)


def _point_segment_m(p: Tuple[float, float], a: Tuple[float, float],
                     b: Tuple[float, float]) -> float:
    dx, dy = b[0] - a[0], b[1] - a[1]
    length2 = dx * dx + dy * dy
    along = (p[0] - a[0]) * dx + (p[1] - a[1]) * dy
    u = 0.0 if length2 == 0.0 else max(0.0, min(1.0, along / length2))
    return math.hypot(p[0] - a[0] - u * dx, p[1] - a[1] - u * dy)


def _inside(p: Tuple[float, float], corners: Sequence[Tuple[float, float]]) -> bool:
    """Return whether ``p`` lies inside the counter-clockwise convex ``corners``."""
    n = len(corners)
    return all((corners[(i + 1) % n][0] - corners[i][0]) * (p[1] - corners[i][1])
               - (corners[(i + 1) % n][1] - corners[i][1]) * (p[0] - corners[i][0]) >= 0.0
               for i in range(n))


def sole_gap_m(a: Pose, b: Pose, sole: Sole) -> float:
    """
    Return the distance between the soles at poses ``a`` and ``b`` (0 when they overlap).

    One pair in plain Python (a tenth of :func:`sole_gaps_m`'s cost for one pose: the turn
    and stride bisections call it hundreds of times); test_turns checks both agree.
    """
    ca, cb = sole_corners(a, sole), sole_corners(b, sole)
    if any(_inside(p, cb) for p in ca) or any(_inside(p, ca) for p in cb):
        return 0.0
    return min(_point_segment_m(p, q[i], q[(i + 1) % 4])
               for p, q in [(p, cb) for p in ca] + [(p, ca) for p in cb] for i in range(4))


def around(centre: Tuple[float, float], yaw_rad: float, foot: int,
           hip_width_m: float) -> Pose:
    """Return the pose of ``foot`` (0 left, 1 right) standing across ``centre`` at a heading."""
    offset = (0.5 if foot == 0 else -0.5) * hip_width_m
    return (centre[0] - math.sin(yaw_rad) * offset, centre[1] + math.cos(yaw_rad) * offset,
            yaw_rad)


def largest_turn_rad(max_turn_rad: float, min_gap_m: float, hip_width_m: float,
                     sole: Sole) -> float:
    """
    Return the largest turn of one foot (<= ``max_turn_rad``) that keeps the soles apart.

    The other foot stands at heading 0 across the same centre; either foot may turn, either
    way (a foot turned outwards brings its heel in, inwards its toe). 0 when even standing
    side by side the soles are closer than ``min_gap_m``.
    """
    def keeps(delta: float) -> bool:
        return all(sole_gap_m(around((0.0, 0.0), sign * delta, foot, hip_width_m),
                              around((0.0, 0.0), 0.0, 1 - foot, hip_width_m), sole)
                   >= min_gap_m for foot in (0, 1) for sign in (1.0, -1.0))

    if keeps(max_turn_rad):
        return max_turn_rad
    lo, hi = 0.0, max_turn_rad
    if not keeps(lo):
        return 0.0
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if keeps(mid) else (lo, mid)
    return lo


def turn_headings(start_yaw_rad: float, goal_yaw_rad: float, delta_rad: float) -> List[float]:
    """
    Return the heading each swing of a turn lands at, the two feet in turn.

    Both feet start at ``start_yaw_rad``; each swing turns its foot ``delta_rad`` past the
    other, the last two land at ``goal_yaw_rad``. Empty when there is nothing to turn.
    """
    turn = goal_yaw_rad - start_yaw_rad
    if abs(turn) <= 1e-12:
        return []
    if delta_rad <= 0.0:
        raise ValueError(f'delta_rad = {delta_rad!r}: must be > 0 to turn')
    count = math.ceil(abs(turn) / delta_rad - 1e-9)
    share = turn / count
    return [start_yaw_rad + share * min(j, count) for j in range(1, count + 2)]


def turn_footholds(params: GaitParams, footholds: Sequence[Foothold],
                   swing_feet: Sequence[int], landings_y: Sequence[float],
                   goal_yaw_rad: float) -> Tuple[List[Foothold], List[int]]:
    """
    Return the footholds and swing feet of a 3D walk that ends turning to ``goal_yaw_rad``.

    After the walk's last swing has brought its foot beside the other, the feet turn in turn
    about their middle (:func:`turn_headings`), the other foot first. A turn from rest with
    no step to make has no such swing: the foot on the side it turns to leads (so a turn to
    the right is the mirror of one to the left). Every swing's landing is then a foothold
    (one more than a walk that does not turn). A walk that does not turn is returned as it
    is. (Turning the last swing's foot as it lands would save a step, but leaves the double
    support before it, from a flat rear foot to the front heel, 14 mm of room.)

    Raises
    ------
    ParameterError
        When ``foot.min_gap_m`` leaves no room to turn at all.

    """
    if not goal_yaw_rad:
        return list(footholds), list(swing_feet)
    foot = params.foot
    width = params.leg.hip_width_m
    delta = largest_turn_rad(params.step.max_turn_rad, foot.min_gap_m, width,
                             (foot.heel_length_m, foot.toe_length_m, foot.width_m))
    if delta <= 0.0:
        raise ParameterError('foot.min_gap_m', foot.min_gap_m, 'must leave the feet room to '
                             f'turn: the soles stand {width - foot.width_m:g} m apart at rest')
    last = footholds[-1]
    centre = (last.x_m, 0.5 * (landings_y[-1] + float(last.y_m or 0.0)))
    holds = list(footholds) + [replace(last, y_m=float(landings_y[-1]))]
    feet = list(swing_feet)
    foot_next = 1 - feet[-1]
    if len(feet) == 1 and footholds[0].x_m == last.x_m and landings_y[0] == footholds[0].y_m:
        # From rest, in place: no swing before the turn; footholds[0] is the first swing's.
        foot_next = 0 if goal_yaw_rad > 0.0 else 1
        holds = list(footholds[:2]) if foot_next == feet[0] else [footholds[1], footholds[0]]
        feet = []
    for heading in turn_headings(0.0, goal_yaw_rad, delta):
        feet.append(foot_next)
        foot_next = 1 - foot_next
        x, y, yaw = around(centre, heading, feet[-1], width)
        holds.append(replace(last, x_m=x, y_m=y, yaw_rad=yaw))
    return holds, feet
