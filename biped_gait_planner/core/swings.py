"""
The swings of a walk (SPEC 7, issue 11): the apex search, the clearance check and the cache.

:func:`plan_swing` plans one swing between its footholds: the apex from the parameters, moved
over the tallest obstacle box, then raised or shifted along the swing (and on rough, stair or
obstacle ground given extra knots above the edges it passes) until every sole point keeps
``terrain.clearance_m`` from the obstacle boxes and risers and, with the pivot contact, stays
above the ground. Swings are planned from x = 0 and kept in :data:`SWINGS`, shared by every
plan, so a re-plan builds no swing twice.
"""

from collections import OrderedDict
from dataclasses import replace
import math
import threading
from typing import Any, cast, Sequence, Tuple

import numpy as np

from .errors import PlanningError
from .foot import FootGeometry
from .params import GaitParams
from .phases import StepTimes
from .step import foot_geometry, Foothold, in_plane, swing_knots, swing_trajectory
from .terrain import Ground

#: The swing check, sampled every CHECK_INTERVAL_S, asks this much more than
#: terrain.clearance_m, so that the sole keeps the clearance between the samples too.
CLEARANCE_MARGIN_M = 0.0005
#: Sampling interval of the swing clearance check.
CHECK_INTERVAL_S = 0.002
#: A sole point this far below the ground counts as penetration in the pivot contact.
GROUND_TOLERANCE_M = 1e-6
#: How many distinct swings (parameters and shape) are kept between plans.
SWING_CACHE_SIZE = 256
#: The digits (m, rad) a cached swing's footholds and apex are rounded to, relative to its start.
SWING_KEY_DIGITS = 12


def _apex(params, ground, k_start, k_support, k_end, s, geometry):
    """Return the apex (x, z) of swing ``s`` (absolute), clearing obstacle boxes."""
    swing_len = k_end.x_m - k_start.x_m
    apex_x = k_start.x_m + params.swing.apex_x_m * swing_len / (2.0 * params.step.length_m)
    apex_z = max(k_start.height_m, k_support.height_m, k_end.height_m) + \
        params.swing.apex_height_m
    boxes = ground.boxes()
    lo, hi = k_start.x_m - geometry.heel_length_m, k_end.x_m + geometry.toe_length_m
    relevant = boxes[(boxes[:, 1] > lo) & (boxes[:, 0] < hi)]
    for x0, x1, _ in relevant:
        if k_end.x_m + geometry.toe_length_m > x0 and k_end.x_m - geometry.heel_length_m < x1:
            raise PlanningError(
                f'step {s + 1}: the foot would land on an obstacle (box from {x0:.3f} m to '
                f'{x1:.3f} m); change terrain.obstacles_m or step.length_m',
                name='terrain.obstacles_m', step=s + 1)
    if len(relevant):
        tallest = relevant[np.argmax(relevant[:, 2])]
        apex_x = 0.5 * (tallest[0] + tallest[1])
        foot_drop = max(geometry.heel_length_m, geometry.toe_length_m) * math.sin(
            max(params.foot.toe_off_angle_rad, params.foot.heel_strike_angle_rad))
        apex_z = max(apex_z, tallest[2] + params.terrain.clearance_m + geometry.ankle_height_m
                     + foot_drop)
    return apex_x, apex_z


def _ground_under(plan_ground, footholds, x):
    """Ground height under x: nearest foothold plane on rough ground, else the profile."""
    if plan_ground.terrain.type != 'rough':
        return plan_ground.height(x)
    fx = np.array([f.x_m for f in footholds])
    near = np.abs(x[..., None] - fx).argmin(axis=-1)
    h = np.array([f.height_m for f in footholds])[near]
    q = np.array([f.slope_rad for f in footholds])[near]
    return h - np.tan(q) * (x - fx[near])


def _step_corner_depth(plan_ground, footholds, sx, sz):
    """
    Return, per sample, how far a rough ground's step corner stands above the sole (<= 0: none).

    The rough ground steps from one foothold's plane to the next halfway between them (as in
    :func:`_ground_under`); the higher side's corner there must not lie above the sole, the
    straight line from heel (column 0) to toe (column -1), nor above the heel's or toe's path
    where it crosses the corner between two samples (interpolated linearly; the samples alone
    miss a toe that rises past the corner within one interval).
    """
    depth = np.full(len(sx), -np.inf)
    if plan_ground.terrain.type != 'rough':
        return depth
    fx = np.unique([f.x_m for f in footholds])
    heel_x, toe_x = sx[:, 0], sx[:, -1]
    edges = 0.5 * (fx[1:] + fx[:-1])
    # Only the edges the swinging sole passes over (a long walk has hundreds).
    for xb in edges[(edges >= sx.min()) & (edges <= sx.max())]:
        side = np.array([xb - 1e-9, xb + 1e-9])
        top = float(_ground_under(plan_ground, footholds, side).max())
        over = (heel_x <= xb) & (xb <= toe_x) & (toe_x > heel_x)
        w = (xb - heel_x[over]) / (toe_x[over] - heel_x[over])
        line = sz[over, 0] + w * (sz[over, -1] - sz[over, 0])
        depth[over] = np.maximum(depth[over], top - line)
        for col in (0, -1):
            x, z = sx[:, col], sz[:, col]
            i = np.flatnonzero((x[:-1] - xb) * (x[1:] - xb) < 0.0)
            w = (xb - x[i]) / (x[i + 1] - x[i])
            depth[i] = np.maximum(depth[i], top - (z[i] + w * (z[i + 1] - z[i])))
    return depth


def _obstacle_edges(ground):
    """
    Return (x0, x1, top) of everything a sole keeps terrain.clearance_m from in the air.

    Obstacle boxes, and on stairs each riser (a face of no length up to its tread).
    """
    if ground.terrain.type == 'stairs':
        t = ground.terrain
        x = ground.origin_x_m + (np.arange(1, t.num_stairs + 1) - 0.5) * ground.step_length_m
        return [(xi, xi, (i + 1) * t.stair_height_m) for i, xi in enumerate(x)]
    return [tuple(row) for row in ground.boxes()]


def _check_swing(params, ground, footholds, swing, x0_m, t0, s, contact):
    """
    Check the clearance of every sole point over one swing; return (sink_m, slip_m).

    ``swing`` is planned from x = 0 and starts at ``x0_m`` (walk time ``t0``).
    """
    g = foot_geometry(params)
    k = swing.knots
    t = np.union1d(np.arange(0.0, k.window_end_s, CHECK_INTERVAL_S), k.times_s)
    p = swing.pitch(t)
    x, z = swing.x(t), swing.z(t)
    for a, b, pivot in swing.pivots:
        inside = (t >= a) & (t <= b)
        (px, _, _), (pz, _, _) = pivot.state(
            p[inside], swing.pitch(t[inside], 1), swing.pitch(t[inside], 2))
        x[inside], z[inside] = px, pz
    x += x0_m
    along = np.array([-g.heel_length_m, -0.5 * g.heel_length_m, 0.0, 0.5 * g.toe_length_m,
                      g.toe_length_m])
    sx, sz = g.sole_point(x[:, None], z[:, None], p[:, None], along[None, :])
    depth = _ground_under(ground, footholds, sx) - sz
    corner = _step_corner_depth(ground, footholds, sx, sz)
    sink = float(max(depth.max(), corner.max(), 0.0))
    worst = np.unravel_index(np.argmax(depth), depth.shape)
    if contact == 'pivot' and depth[worst] > GROUND_TOLERANCE_M:
        name = ('heel', 'rear sole', 'mid sole', 'front sole', 'toe')[worst[1]]
        raise PlanningError(
            f'step {s + 1}: the {name} passes {1000 * depth[worst]:.1f} mm below the ground at '
            f't = {t0 + t[worst[0]]:.3f} s', step=s + 1, time_s=t0 + t[worst[0]])
    i = int(np.argmax(corner))
    if contact == 'pivot' and corner[i] > GROUND_TOLERANCE_M:
        raise PlanningError(
            f'step {s + 1}: the sole passes {1000 * corner[i]:.1f} mm below the edge of the '
            f'ground between two footholds at t = {t0 + t[i]:.3f} s', step=s + 1,
            time_s=t0 + t[i])
    c = params.terrain.clearance_m
    for k, (x0, x1, h) in enumerate(_obstacle_edges(ground), 1):
        # Euclidean distance of every sole point to the box [x0, x1] x [ground, h]
        dx = np.maximum(np.maximum(x0 - sx, sx - x1), 0.0)
        dz = np.maximum(sz - h, 0.0)
        gap = np.where((dx == 0.0) & (dz == 0.0), -np.minimum(h - sz, np.minimum(
            sx - x0, x1 - sx)), np.hypot(dx, dz))
        if gap.min() < c + CLEARANCE_MARGIN_M:
            i = np.unravel_index(np.argmin(gap), gap.shape)
            what = 'riser' if ground.terrain.type == 'stairs' else 'obstacle'
            raise PlanningError(
                f'step {s + 1}: the sole passes {1000 * gap[i]:.1f} mm from the {what} {k} at '
                f'{x0:.3f} m (it must keep terrain.clearance_m = {c:g} + '
                f'{1000 * CLEARANCE_MARGIN_M:g} mm) at t = {t0 + t[i[0]]:.3f} s',
                name='terrain.clearance_m', step=s + 1, time_s=t0 + t[i[0]])
    slip = 0.0
    if contact == 'knots':
        tx, _ = g.toe(x, z, p)
        hx, _ = g.heel(x, z, p)
        toe_phase = t <= k.times_s[1]
        heel_phase = t >= k.times_s[3]
        slip = float(max(np.ptp(tx[toe_phase]), np.ptp(hx[heel_phase])))
    return sink, slip


#: Apex raises tried, one after the other, when a swing does not clear the terrain.
APEX_RAISES_M = np.arange(0.0, 0.2001, 0.01)


def _apex_candidates(params, start, end, apex_x, apex_z, level):
    """Apex choices in the order tried: the preferred one, then higher and shifted ones."""
    if level:
        return [(apex_x, apex_z)]
    g = foot_geometry(params)
    lo = start.x_m + g.toe_length_m
    hi = end.x_m - g.heel_length_m
    shifts = [apex_x] + [x for x in np.linspace(lo, hi, 7)[1:-1] if abs(x - apex_x) > 1e-9]
    return [(x, apex_z + dz) for dz in APEX_RAISES_M for x in shifts]


class _SwingCache:
    """
    Swings relative to their start, by parameters and shape, shared by all plans (thread-safe).

    A swing depends only on the parameters of :func:`_swing_key` and on its footholds and apex
    relative to its start, so re-planning (a new goal, a takeover, other hip offsets or step
    count) builds no swing twice. The clearance report is kept only for level ground, where it
    does not depend on where the swing is. Bounded: the least recently used entries go first.
    """

    def __init__(self, size: int):
        self._size = size
        self._items: OrderedDict = OrderedDict()
        self._lock = threading.Lock()

    def get(self, key):
        """Return ``(swing, report)`` or None."""
        with self._lock:
            item = self._items.get(key)
            if item is not None:
                self._items.move_to_end(key)
            return item

    def clear(self) -> None:
        """Forget every swing."""
        with self._lock:
            self._items.clear()

    def put(self, key, swing, report) -> None:
        """Keep ``swing`` (and its level-ground clearance ``report``, or None)."""
        with self._lock:
            self._items[key] = (swing, report)
            self._items.move_to_end(key)
            while len(self._items) > self._size:
                self._items.popitem(last=False)


SWINGS = _SwingCache(SWING_CACHE_SIZE)


def _swing_key(params):
    """
    Return the parameters a swing and its level-ground clearance report depend on.

    :func:`swing_knots` reads ``timing``, ``foot`` and ``swing`` (the landing knot; the apex
    comes in as numbers) and, for the foot angles of a short swing (:func:`~.step.foot_angles`),
    ``step.length_m``; :func:`swing_trajectory` the ``walk`` interpolation and contact model,
    and :func:`_check_swing` on level ground (no boxes, zero height) the ``foot`` geometry and
    ``walk.contact``. Hip, leg, terrain and the step count do not enter.
    """
    walk = params.walk
    return (params.timing, params.foot, params.swing, params.step.length_m, walk.method,
            walk.boundary, walk.contact, walk.via_velocities)


def plan_swing(params: GaitParams, ground: Ground, footholds: Sequence[Foothold], s: int,
               geometry: FootGeometry) -> Tuple[Any, Tuple[float, float]]:
    """
    Plan swing ``s``, raising or moving its apex until every sole point clears the terrain.

    Identical swings (same :func:`_swing_key` and local shape) are built once (``SWINGS``).

    Parameters
    ----------
    params : GaitParams
        Validated parameters.
    ground : Ground
        The walk's ground (terrain profile, obstacle boxes).
    footholds : sequence of Foothold
        The walk's footholds: swing ``s`` goes from ``footholds[s]`` over ``footholds[s + 1]``
        (the support foot) to ``footholds[s + 2]`` (the last one for the last swing).
    s : int
        The 0-based swing index (it starts at walk time ``s T_c``).
    geometry : FootGeometry
        The foot geometry of ``params``.

    Returns
    -------
    tuple
        ``((swing, x0_m), (sink_m, slip_m))``: the :class:`SwingTrajectory`, planned from
        x = 0, starts at ``x0_m``; the deepest sole point below the ground and (knots contact)
        the largest slip of the toe or heel.

    Raises
    ------
    PlanningError
        When no apex (raised, shifted or with knots above the edges) clears the terrain, or
        the foot would land on an obstacle (names the step).

    """
    start, support = footholds[s], footholds[s + 1]
    end = footholds[min(s + 2, len(footholds) - 1)]
    after = footholds[s + 3] if s + 3 < len(footholds) else None
    apex_x, apex_z = _apex(params, ground, start, support, end, s, geometry)
    x0 = start.x_m
    level = ground.terrain.type == 'level'
    first_error: PlanningError | None = None
    params_key = _swing_key(params)
    t0 = StepTimes.of(params.timing).start_s(s)
    for apex_x, apex_z in _apex_candidates(params, start, end, apex_x, apex_z, level):
        # The swing is built from its key's rounded numbers, so it is a function of its key:
        # a plan never depends on which near-equal swing (1e-16 apart) filled the cache first.
        shape = tuple(round(v, SWING_KEY_DIGITS) for v in (
            end.x_m - x0, start.height_m, start.slope_rad, end.height_m, end.slope_rad,
            apex_x - x0, apex_z))
        # Whether the feet have headings decides whether the swing rolls them (step.rolls).
        turned = tuple(in_plane(f) for f in (start, end, after))
        key = (params_key,) + shape + (turned if any(turned) else ())
        cached = SWINGS.get(key)
        if cached is None:
            length, height0, slope0, height1, slope1, local_apex_x, local_apex_z = shape
            yaw = [1.0 if flag else None for flag in turned]
            try:
                local = swing_knots(params, Foothold(0.0, height0, slope0, yaw_rad=yaw[0]),
                                    Foothold(length, height1, slope1, yaw_rad=yaw[1]),
                                    local_apex_x, local_apex_z, step=s + 1,
                                    after=Foothold(length, height1, slope1, yaw_rad=yaw[2]))
            except PlanningError as exc:
                first_error = first_error or exc
                continue
            cached = (swing_trajectory(params, local), None)
            SWINGS.put(key, *cached)
        swing, report = cached
        if report is not None and level:
            return (swing, x0), report
        try:
            report = _check_swing(params, ground, footholds, swing, x0, t0, s,
                                  params.walk.contact)
        except PlanningError as exc:
            first_error = first_error or exc
            continue
        if level:
            SWINGS.put(key, swing, report)
        return (swing, x0), report
    if level:
        raise cast(PlanningError, first_error)
    for via, apex_z in _corner_candidates(params, ground, start, end, apex_z, geometry):
        apex_x = 0.5 * (via[0][0] + via[1][0])
        try:
            local = swing_knots(params, replace(start, x_m=0.0), replace(end, x_m=end.x_m - x0),
                                apex_x - x0, apex_z, step=s + 1, after=after,
                                via=[(x - x0, z) for x, z in via])
            swing = swing_trajectory(params, local)
            report = _check_swing(params, ground, footholds, swing, x0, t0, s,
                                  params.walk.contact)
        except PlanningError:
            continue
        return (swing, x0), report
    error = cast(PlanningError, first_error)
    raise PlanningError(f'{error}; no apex up to {APEX_RAISES_M[-1]:.2f} m higher, '
                        f'shifted along the swing or with knots above the edges clears it',
                        name=error.name, step=error.step, time_s=error.time_s)


def _corner_candidates(params, ground, start, end, apex_z, geometry):
    """
    Yield extra swing knots above the near and far edges of what the swing passes over.

    Obstacle boxes and risers between the swing's footholds; the ankle over each edge high
    enough for the lowest sole point to clear it by terrain.clearance_m, then higher.
    """
    if params.walk.contact != 'pivot':
        return
    lo, hi = start.x_m + geometry.toe_length_m, end.x_m - geometry.heel_length_m
    edges = [e for e in _obstacle_edges(ground) if e[1] >= lo and e[0] <= hi]
    if not edges:
        return
    x_near, x_far = min(e[0] for e in edges), max(e[1] for e in edges)
    top = max(e[2] for e in edges)
    drop = max(geometry.heel_length_m, geometry.toe_length_m) * math.sin(
        max(params.foot.toe_off_angle_rad, params.foot.heel_strike_angle_rad))
    clear = top + params.terrain.clearance_m + geometry.ankle_height_m + drop
    for dz in APEX_RAISES_M:
        for lead in (0.5, 0.25, 0.75, 0.0, 1.0):
            via = ((x_near - lead * geometry.toe_length_m, clear + dz),
                   (x_far + lead * geometry.heel_length_m, clear + dz))
            yield via, max(apex_z, clear + dz)
