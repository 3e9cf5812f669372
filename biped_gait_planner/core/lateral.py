"""
The lateral half of a 3D walk (issue 15, ``walk.lateral``): channels, joints, ZMP and support.

A 3D walk has three more Cartesian channels after the nine sagittal ones
(:data:`LATERAL_CHANNELS`: the feet's y, constant at +-hip_width / 2 on level ground, and the
hip's y, fitted by :mod:`.zmp_hip` to a lateral ZMP reference), twelve joints
(:data:`~.legs3d.JOINT_NAMES_3D`, by the IK of :mod:`.legs3d`) and the exact ZMP (x and y)
of ``urdf/biped.urdf``'s rigid bodies (:mod:`.body3d`). The lateral support at a time is the
y extent of the soles in contact (each ``foot.width_m`` wide about its centre line).
"""

from dataclasses import dataclass, replace
from typing import Any, List, Sequence, Tuple

import numpy as np
from scipy.interpolate import PPoly

from . import interpolation as ip, kernels
from .body3d import Motion, point_wrench, robot_wrench, shipped_robot_3d, Wrench3D
from .efforts import joint_efforts, motion_of
from .legs3d import FEET, joint_arrays, KINDS, legs_3d
from .phases import StepTimes
from .stability import contact_points, Support, support

#: The lateral channels, in the columns after the nine sagittal ones (9 to 14): the y, then
#: the headings (rad, about +z; the pelvis's is ``hip_yaw``).
YAW_CHANNELS = ('left_foot_yaw', 'right_foot_yaw', 'hip_yaw')
LATERAL_CHANNELS = ('left_ankle_y', 'right_ankle_y', 'hip_y') + YAW_CHANNELS
#: A 3D walk from rest stands this long on both feet before the first swing: the hip sways
#: over the first stance foot (the lateral ZMP first moves to the swing foot), as the hip of
#: a running walk does in every double support. Without it the ZMP would have to cross from
#: the centre to the stance foot in the first toe-off (T_d) with the hip at rest.
LEAD_IN_S = 0.6
#: Times after a lead-in are rounded to this many decimals (see :func:`lead_in`).
TIME_DIGITS = 12


def channels_3d(sagittal) -> tuple:
    """Return the fifteen Cartesian channels of a 3D walk: the sagittal ones, y, the yaws."""
    return tuple(sagittal) + LATERAL_CHANNELS


@dataclass(frozen=True)
class LateralTracks:
    """
    The feet's y and yaw and the hip's y and yaw (PPolys on [0, duration]) of a 3D walk.

    A foot's y and heading are its foothold's (:attr:`~.step.Foothold.y_m`,
    :attr:`~.step.Foothold.yaw_rad`) while it touches the ground; a side step or a turn
    moves them between toe-off and heel strike, from rest to rest (C2). The pelvis heading
    is the feet's mean, so each hip yaw joint turns half the feet's difference.
    """

    feet_y: tuple
    hip_y: PPoly
    feet_yaw: tuple = ()

    @classmethod
    def of(cls, params, footholds, swing_feet, landings, duration_s,
           lead_s=0.0) -> 'LateralTracks':
        """
        Return the feet's y and yaw over the walk and the hip centred between them at the start.

        ``footholds`` are the walk's (rear, front, ...: the first two give the feet's pose at
        the start), ``swing_feet`` each swing's foot and ``landings`` the footholds it lands
        on; the hip y is a placeholder the planner's fit replaces. ``lead_s``: how long the
        walk stands before its first swing (:attr:`~.walk.WalkPlan.lead_s`).
        """
        def track(value):
            return _air_moves(params, [value(f) for f in footholds[:2]], swing_feet,
                              [value(f) for f in landings], duration_s, lead_s)

        middle = 0.5 * (footholds[0].y_m + footholds[1].y_m)
        return cls(track(lambda f: f.y_m), ip.constant(0.0, duration_s, middle),
                   track(lambda f: f.yaw_rad or 0.0))

    @property
    def hip_yaw(self) -> PPoly:
        """Return the pelvis heading: the mean of the feet's."""
        both = ip.merge(list(self.feet_yaw))
        return PPoly.construct_fast(both.c.sum(axis=-1) * 0.5, both.x, extrapolate=False)

    def merged(self) -> PPoly:
        """Return one PPoly of the six lateral channels (:data:`LATERAL_CHANNELS`)."""
        return ip.merge([self.feet_y[0], self.feet_y[1], self.hip_y, self.feet_yaw[0],
                         self.feet_yaw[1], self.hip_yaw])

    def with_hip_y(self, hip_y: PPoly) -> 'LateralTracks':
        """Return these feet with another hip y."""
        return replace(self, hip_y=hip_y)

    def with_feet_y(self, feet_y: tuple) -> 'LateralTracks':
        """Return these tracks with other feet y (left, right PPolys)."""
        return replace(self, feet_y=feet_y)


def _air_moves(params, start, swing_feet, landings, duration_s, lead_s) -> tuple:
    """
    Return each foot's value (left, right PPolys) that swings move in the air.

    ``start`` holds the values of the first two footholds (the first swing foot's first),
    ``landings`` each swing's landing value; a swing that changes it moves from toe-off
    to heel strike, C2 from rest to rest.
    """
    times = StepTimes.of(params.timing)
    lift, strike = times.knots_s[1], times.knots_s[3]
    y = list(start)
    if swing_feet and swing_feet[0] == 1:
        y.reverse()   # the first swing foot's first: (left, right) from here
    pieces: list = [[], []]
    now = [0.0, 0.0]
    for s, foot in enumerate(swing_feet):
        y1 = landings[s]
        if y1 == y[foot]:
            continue
        t0 = round(times.start_s(s) + lead_s + lift, TIME_DIGITS)
        t1 = round(times.start_s(s) + lead_s + strike, TIME_DIGITS)
        pieces[foot] += [ip.constant(now[foot], t0, y[foot]),
                         ip.join(t0, (y[foot], 0.0, 0.0), t1, (y1, 0.0, 0.0), 3)]
        y[foot], now[foot] = y1, t1
    return tuple(ip.concatenate(pieces[f] + [ip.constant(now[f], duration_s, y[f])])
                 for f in range(2))


def lead_in(tracks: Sequence[Any], hip: Sequence[PPoly],
            lead_s: float) -> Tuple[List[Any], Tuple[PPoly, ...]]:
    """
    Return feet tracks and hip (x, z, pitch) delayed by ``lead_s``, standing still before.

    ``tracks`` are :class:`~.walk.FootTrack` s starting at rest (as a walk from rest does);
    their pivot intervals move with them. The delayed times are rounded to
    :data:`TIME_DIGITS`: one instant summed in two orders (a swing start plus a knot, or a
    knot plus the lead) would otherwise be two times 4e-16 s apart, and a hip knot on one
    with a foot's on the other makes a sliver between them where the hip's acceleration has
    jumped and the foot's not.
    """
    def delayed(pp):
        pp = ip.concatenate([ip.constant(0.0, lead_s, float(pp(pp.x[0]))),
                             ip.shifted(pp, lead_s)])
        x = np.round(pp.x, TIME_DIGITS)
        keep = np.diff(x) > 0.0   # pieces that rounding leaves empty go
        return PPoly.construct_fast(pp.c[:, keep], np.append(x[:-1][keep], x[-1]),
                                    extrapolate=False)

    moved = []
    for track in tracks:
        pivots = track.pivots.copy()
        pivots[:, :2] = np.round(pivots[:, :2] + lead_s, TIME_DIGITS)
        moved.append(replace(track, x=delayed(track.x), z=delayed(track.z),
                             pitch=delayed(track.pitch), pivots=pivots))
    return moved, tuple(delayed(pp) for pp in hip)


def columns_of(channels) -> dict:
    """Return channel name -> column."""
    return {name: i for i, name in enumerate(channels)}


def leg_joints(params, channels, pos, vel, acc):
    """Return the two legs' joints (:class:`~.legs3d.Leg3D`) of 3D Cartesian samples."""
    return legs_3d(params, pos, vel, acc, columns_of(channels))


def joint_jets(legs) -> dict:
    """Return joint name -> :class:`~.jet.Jet` of the two :class:`~.legs3d.Leg3D`."""
    return {f'{side}_{kind}': q for side, leg in zip(FEET, legs)
            for kind, q in zip(KINDS, leg.joints())}


def wrench_3d(params, channels, pos, vel, acc, legs,
              moving: Motion | None = None) -> Wrench3D:
    """
    Return the ground reaction of the ``zmp.model``: the URDF's bodies or one hip mass.

    ``legs`` are the two :class:`~.legs3d.Leg3D` of the samples, ``moving`` their
    :func:`~.efforts.motion_of` when already computed.
    """
    col = columns_of(channels)
    hip = [col[f'hip_{axis}'] for axis in 'xyz']
    if params.zmp.model == 'point':
        return point_wrench(1.0, pos[:, hip], acc[:, hip])
    robot = shipped_robot_3d()
    if moving is None:
        moving = motion_of(robot, channels, pos, vel, acc, joint_jets(legs))
    return robot_wrench(robot, moving)


def sole_corners(plan, points, pos) -> np.ndarray:
    """
    Return the corners (n, 8, 2) of the soles in contact: x, y (NaN for a foot in the air).

    Each foot's contact points on its centre line (:func:`~.stability.contact_points`: heel
    and toe of a flat foot, the toe or the heel alone when it rolls), ``foot.width_m / 2``
    to either side, turned about the ankle by the foot's heading (the left foot's four, then
    the right's). Facing +x they are the points themselves, bit for bit.
    """
    half = 0.5 * plan.params.foot.width_m
    col = columns_of(plan.channels)
    corners = []
    for foot, side in enumerate(FEET):
        lo_x, _, hi_x, _ = points[foot]
        ankle_x, y = pos[:, 3 * foot], pos[:, col[f'{side}_ankle_y']]
        yaw = pos[:, col[f'{side}_foot_yaw']]
        c, s = np.cos(yaw), np.sin(yaw)
        for x in (lo_x, hi_x):
            arm = x - ankle_x
            corners += [np.column_stack([x + (c - 1.0) * arm - s * dy, y + dy * c + s * arm])
                        for dy in (-half, half)]
    return np.stack(corners, axis=1)


def support_3d(plan, points, pos) -> Support:
    """Return the :class:`~.stability.Support` of a 3D walk: its ends the soles' x extent."""
    corners = sole_corners(plan, points, pos)[..., 0]
    sup = support(points)
    with np.errstate(invalid='ignore'):
        return replace(sup, rear_x_m=np.fmin.reduce(corners, axis=1),
                       front_x_m=np.fmax.reduce(corners, axis=1))


def reference_extents(plan, points, pos) -> tuple:
    """
    Return the x and y extents (x_lo, x_hi, y_lo, y_hi) the ZMP reference keeps within.

    A foot facing +x brings its contact as :func:`support_3d` and :func:`lateral_support`
    have it. A turned foot (which touches flat, :func:`~.step.rolls`) brings its bounding
    box about the sole's centre, shrunk until it lies inside the turned sole (the sole
    itself at a quarter turn): a reference within that box is within the sole, which the
    bounding box would not promise.
    """
    b = 0.5 * plan.params.foot.width_m
    col = columns_of(plan.channels)
    lows: list = [[], []]
    highs: list = [[], []]
    for foot, side in enumerate(FEET):
        lo_x, _, hi_x, _ = points[foot]
        ax, ay = pos[:, 3 * foot], pos[:, col[f'{side}_ankle_y']]
        yaw = pos[:, col[f'{side}_foot_yaw']]
        c, s = np.abs(np.cos(yaw)), np.abs(np.sin(yaw))
        half = 0.5 * (hi_x - lo_x)
        middle = 0.5 * (lo_x + hi_x) - ax
        # The bounding box (a c + b s, a s + b c) scaled by k until its corners touch the sole.
        with np.errstate(invalid='ignore', divide='ignore'):
            k = np.minimum(half / (half + 2.0 * b * s * c), b / (b + 2.0 * half * s * c))
        x0 = ax + np.cos(yaw) * middle
        y0 = ay + np.sin(yaw) * middle
        turned, air = yaw != 0.0, np.isnan(lo_x)
        for i, (exact_lo, exact_hi, centre, size) in enumerate(
                ((lo_x, hi_x, x0, k * (half * c + b * s)),
                 (ay - b, ay + b, y0, k * (half * s + b * c)))):
            lows[i].append(np.where(air, np.nan, np.where(turned, centre - size, exact_lo)))
            highs[i].append(np.where(air, np.nan, np.where(turned, centre + size, exact_hi)))
    with np.errstate(invalid='ignore'):
        return tuple(f(np.stack(v), axis=0) for i in range(2)
                     for f, v in ((np.fmin.reduce, lows[i]), (np.fmax.reduce, highs[i])))


def lateral_support(plan, points, pos):
    """
    Return the lateral support (lo_y, hi_y) at each sample and whether each foot touches.

    ``points`` are :func:`~.stability.contact_points` of the samples; the support is the y
    extent of the :func:`sole_corners` (a foot facing +x: its centre line +-
    ``foot.width_m / 2``).
    """
    corners = sole_corners(plan, points, pos)[..., 1]
    touching = [~np.isnan(points[foot][0]) for foot in range(len(FEET))]
    with np.errstate(invalid='ignore'):
        lo = np.fmin.reduce(corners, axis=1)
        hi = np.fmax.reduce(corners, axis=1)
    none = ~(touching[0] | touching[1])
    lo[none], hi[none] = np.inf, -np.inf
    return lo, hi, touching


def zmp_xy(wrench: Wrench3D, sup):
    """
    Return the ZMP (x, y): x on the support line of ``sup``, y at that point's height.

    The x is the point of the line (rear to front contact) where the reaction has no moment
    about y, as the sagittal walk's; y is the lateral ZMP on the horizontal plane there.
    """
    f, m = wrench.force_n, wrench.moment_nm
    line_c = sup.rear_z_m - sup.slope * sup.rear_x_m
    with np.errstate(divide='ignore', invalid='ignore'):
        x = (m[:, 1] - line_c * f[:, 0]) / (sup.slope * f[:, 0] - f[:, 2])
        height = line_c + sup.slope * x
        return x, (height * f[:, 1] + m[:, 0]) / f[:, 2]


def lateral_samples(plan, t, pos, vel, acc, points, sup, samples_type,
                    efforts: bool = True) -> Any:
    """
    Return the :class:`~.walk.Samples` of a 3D walk (twelve joints, ZMP x and y, efforts).

    ``pos``, ``vel``, ``acc`` hold the plan's twelve Cartesian channels at ``t``; ``points``
    and ``sup`` the contact points and support there; ``efforts``: the joint torques too.
    """
    channels = plan.channels
    legs = leg_joints(plan.params, channels, pos, vel, acc)
    joints = joint_arrays(legs)
    moving = motion_of(shipped_robot_3d(), channels, pos, vel, acc, joint_jets(legs))
    wrench = wrench_3d(plan.params, channels, pos, vel, acc, legs, moving)
    zmp_x, zmp_y = zmp_xy(wrench, sup)
    effort = joint_efforts(plan, t, (pos, vel, acc), joints, points, moving,
                           None if plan.params.zmp.model == 'point' else wrench) \
        if efforts else None
    return samples_type(t_s=t, position=pos, velocity=vel, acceleration=acc,
                        joint_position=joints[0], joint_velocity=joints[1],
                        joint_acceleration=joints[2], zmp_x_m=zmp_x, zmp_y_m=zmp_y,
                        joint_effort=effort)


def legs_reaction_3d(plan, cartesian, hips, moving):
    """
    Return the legs' part of the 3D ground reaction not in ``moving``, with the fit's hip.

    ``cartesian`` is (position, velocity, acceleration) of the walk's twelve channels at the
    fit times; ``hips`` the hip x and the hip y, each (position, velocity, acceleration)
    arrays, to put into their columns; ``moving`` the (mass, cx, cz) that the fit moves with
    the hip. Returns (F_x, F_y, F_z, M_x, M_y) about the world origin, or None where a leg
    cannot reach a pose.
    """
    col = columns_of(plan.channels)
    pos, vel, acc = (a.copy() for a in cartesian)
    for order, a in enumerate((pos, vel, acc)):
        a[:, col['hip_x']] = hips[0][order]
        a[:, col['hip_y']] = hips[1][order]
    legs = leg_joints(plan.params, plan.channels, pos, vel, acc)
    whole = wrench_3d(plan.params, plan.channels, pos, vel, acc, legs)
    mass, cx, cz = moving
    yaw = pos[:, col['hip_yaw']]   # the centre is cx ahead of the hip along its heading
    hip = pos[:, [col['hip_x'], col['hip_y'], col['hip_z']]] + np.column_stack(
        [cx * np.cos(yaw), cx * np.sin(yaw), np.full(len(yaw), cz)])
    own = point_wrench(mass, hip, acc[:, [col['hip_x'], col['hip_y'], col['hip_z']]])
    f, m = whole.force_n - own.force_n, whole.moment_nm - own.moment_nm
    out = (f[:, 0], f[:, 1], f[:, 2], m[:, 0], m[:, 1])
    return out if all(np.isfinite(v).all() for v in out) else None


def lateral_margins(plan, samples) -> dict:
    """
    Return the lateral ZMP margins of a 3D walk (negative: outside).

    The smallest distance of the ZMP y inside the lateral support, over single and over
    double support.
    """
    points = contact_points(plan, samples.t_s, samples.position)
    lo, hi, (left, right) = lateral_support(plan, points, samples.position)
    inside = np.minimum(samples.zmp_y_m - lo, hi - samples.zmp_y_m)
    single, double = left ^ right, left & right
    return {'lateral_margin_m': float(inside[single].min()) if single.any() else float('nan'),
            'double_support_lateral_margin_m':
                float(inside[double].min()) if double.any() else float('nan')}


def polygon_outside(plan, points, pos, zmp_x, zmp_y):
    """
    Return how far the ZMP (x, y) lies outside the support polygon (<= 0: inside).

    The polygon is the convex hull of the :func:`sole_corners` in contact. The distance is
    the largest over the hull's edges of the ZMP's distance beyond the edge's line (the
    Euclidean distance where the nearest point is on an edge, a little less near a corner).
    """
    p = sole_corners(plan, points, pos)                 # (n, 8, 2), NaN where in the air
    z = np.column_stack([zmp_x, zmp_y])
    outside = np.full(len(pos), -np.inf)
    down = [~np.isnan(points[foot][0]) for foot in range(len(FEET))]
    # Each set of feet in contact on its own: a foot in the air brings no corners.
    for rows, columns in ((down[0] & down[1], slice(0, 8)), (down[0] & ~down[1], slice(0, 4)),
                          (~down[0] & down[1], slice(4, 8))):
        if rows.any():
            outside[rows] = kernels.hull_outside(p[rows, columns], z[rows])
    return outside
