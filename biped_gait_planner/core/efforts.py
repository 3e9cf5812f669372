"""
Feedforward joint efforts of a planned motion (SPEC 16): inverse dynamics of the URDF.

The ground's reaction (:func:`~.body3d.robot_wrench`: force F and moment M about the world
origin) is shared between the feet in contact (:func:`foot_loads`), and every joint's torque is
what its subtree needs less what the ground gives that subtree's foot
(:func:`~.body3d.joint_torques`). The same code serves the 3D robot (``urdf/biped.urdf``) and
the sagittal one (``urdf/biped_sagittal.urdf``, read as a tree on a base at y = 0).

The sharing rule (docs/design.md, "Feedforward efforts"): along the line of action of F the
reaction is the same, so every point r is projected along F onto z = 0,
``pi(r) = (r_x - r_z F_x / F_z, r_y - r_z F_y / F_z)``, and the total reaction is F at
``T = (-M_y / F_z, M_x / F_z)`` (its ZMP on z = 0) with a free moment about z. A foot in
contact covers the box of its sole there: in x its :func:`~.stability.contact_points` (heel to
toe when flat, the toe or heel edge when it rolls), in y its sole's ``foot.width_m`` (3D; the
sagittal robot's plane takes any lateral moment, so y is free). Foot k gets the share a_k of F
and of the free moment at a centre of pressure u_k in its box with ``a_L u_L + a_R u_R = T``:

- single support: the stance foot takes everything (its CoP is the ZMP);
- double support: a preferred share from time, ``w_k / (w_L + w_R)``, each foot's weight
  ``w_k = clip(min((t - strike_k) / T_d, (toe_off_k - t) / T_d), 0, 1)`` rising from 0 at its
  heel strike and falling to 0 at its toe-off (T_d the double support), is clipped to the
  shares for which CoPs inside both boxes exist (an interval: the condition is linear in a);
- the CoPs: per axis ``u_L = T + a_R s``, ``u_R = T - a_L s`` (the total holds for every s),
  with s the value nearest 0 that keeps both inside their boxes: each CoP as near the ZMP as
  its own sole allows.

Every step is continuous in time, so the shares and efforts are, except where a sole's contact
itself jumps (a heel lifting: the CoP must leave the heel). The feet's wrenches always add up to
the total; only a ZMP outside the support (an infeasible plan) puts a CoP outside its sole.
"""

from dataclasses import dataclass
import functools
from typing import cast, Tuple

import numpy as np

from .body import shipped_urdf_path
from .body3d import (cross, joint_torques, Motion, motion, read_urdf_3d, Robot3D,
                     robot_wrench, shipped_robot_3d)
from .jet import Jet
from .legs3d import FEET
from .phases import StepTimes

#: Two box ends closer than this are one (the bound they would give is ill-conditioned).
EQUAL_ENDS_M = 1e-12


@functools.lru_cache(maxsize=None)
def sagittal_robot_3d() -> Robot3D:
    """Return the sagittal URDF's rigid bodies as a tree (read once)."""
    return read_urdf_3d(shipped_urdf_path())


def plan_robot(plan) -> Robot3D:
    """Return the tree of a plan's URDF: the 3D robot, or the sagittal one."""
    return sagittal_robot_3d() if plan.lateral is None else shipped_robot_3d()


def motion_of(robot: Robot3D, channels, pos, vel, acc, joints) -> Motion:
    """
    Return the :class:`~.body3d.Motion` of Cartesian samples (columns ``channels``) and joints.

    ``joints`` maps a joint name to its :class:`~.jet.Jet`. The pelvis is at (hip_x, hip_y,
    hip_z) (hip_y 0 for the sagittal walk), turned by hip_yaw (a walk that turns) and
    pitched by hip_pitch.
    """
    col = {name: i for i, name in enumerate(channels)}

    def jet(name: str) -> Jet:
        if name not in col:
            return Jet.constant(0.0, Jet(pos[:, 0], None, None))  # type: ignore[arg-type]
        i = col[name]
        return Jet(pos[:, i], vel[:, i], acc[:, i])

    base = tuple(jet(f'hip_{axis}') for axis in 'xyz')
    turning = 'hip_yaw' in col and bool(np.any(pos[:, col['hip_yaw']]))
    return motion(robot, base, jet('hip_pitch'), joints, jet('hip_yaw') if turning else None)


@dataclass(frozen=True)
class FootLoads:
    """
    The ground reaction shared between the feet (FEET order), per sample.

    ``share`` (n, 2) of the total force; ``cop_m`` (n, 2, 3) each foot's centre of pressure;
    ``force_n`` and ``moment_nm`` (n, 2, 3) the wrench on each foot, the moment about the
    world origin. A foot in the air has share 0 and a zero wrench (its CoP is NaN).
    """

    share: np.ndarray
    cop_m: np.ndarray
    force_n: np.ndarray
    moment_nm: np.ndarray


def load_weights(plan, t_s) -> np.ndarray:
    """
    Return each foot's preferred weight (n, 2): 0 at its heel strike and at its toe-off.

    It rises over the double support (T_d) after a strike and falls over the T_d before a
    toe-off; a foot standing since before the walk has no strike, one standing to its end no
    toe-off (weight 1 then). The phases are those of :func:`~.stability.contact_points` (the
    time in the swing, with its 1e-9 s), so a weight is 0 at the very sample a contact ends.
    """
    times = StepTimes.of(plan.params.timing)
    toe_off, strike = times.double_support_end_s, times.period_s
    eps = 1e-9
    start = plan.request.get('start')
    starts = plan.swing_start_s
    out = np.empty((len(t_s), 2))
    for foot, side in enumerate(FEET):
        mine = starts[np.asarray(plan.swing_feet) == foot]
        first = -np.inf   # the strike of the contact the walk starts on
        if start is not None and side != start['rear_foot']:
            tail = float(start.get('front_flat_s') or start['front_x']['x'][-1])
            first = tail - (cast(float, times.foot_flat_s) - strike)
        if not len(mine):
            out[:, foot] = np.clip((t_s - first) / toe_off, 0.0, 1.0)
            continue
        i = np.searchsorted(mine, t_s, side='right') - 1
        tau = np.where(i >= 0, t_s - mine[np.maximum(i, 0)], -np.inf)
        struck = tau >= strike - eps
        before = np.where(i >= 1, mine[np.maximum(i - 1, 0)] + strike, first)
        since = np.where(struck, tau - strike, t_s - before)
        later = np.where(i + 1 < len(mine), mine[np.minimum(i + 1, len(mine) - 1)] + toe_off
                         - t_s, np.inf)
        until = np.where((i >= 0) & ~struck & (tau <= toe_off + eps), toe_off - tau, later)
        out[:, foot] = np.clip(np.minimum(since, until) / toe_off, 0.0, 1.0)
    return out


def _share_bounds(lo, hi, target, boxes) -> tuple:
    """
    Narrow [lo, hi] (the left foot's shares) to those with CoPs inside both boxes.

    ``boxes`` are the left and right (low, high) on one axis, ``target`` the total's point:
    ``a low_L + (1 - a) low_R <= target <= a high_L + (1 - a) high_R``.
    """
    (l0, l1), (r0, r1) = boxes
    # A target outside both boxes (a ZMP outside the support) counts as the nearest end.
    target = np.clip(target, np.minimum(l0, r0), np.maximum(l1, r1))
    with np.errstate(divide='ignore', invalid='ignore'):
        for c, d in ((l0 - r0, target - r0), (r1 - l1, r1 - target)):   # c a <= d
            ratio = d / c
            hi = np.where(c > EQUAL_ENDS_M, np.minimum(hi, ratio), hi)
            lo = np.where(c < -EQUAL_ENDS_M, np.maximum(lo, ratio), lo)
    return lo, hi


def _cops(share_left, target, boxes) -> tuple:
    """Return the left and right CoP on one axis: each nearest the target its box allows."""
    (l0, l1), (r0, r1) = boxes
    a_l, a_r = share_left, 1.0 - share_left
    with np.errstate(divide='ignore', invalid='ignore'):
        s_lo = np.maximum(np.where(a_r > 0.0, (l0 - target) / a_r, -np.inf),
                          np.where(a_l > 0.0, (target - r1) / a_l, -np.inf))
        s_hi = np.minimum(np.where(a_r > 0.0, (l1 - target) / a_r, np.inf),
                          np.where(a_l > 0.0, (target - r0) / a_l, np.inf))
    s = np.minimum(np.maximum(0.0, s_lo), s_hi)
    s = np.where(np.isfinite(s), s, 0.0)
    return target + a_r * s, target - a_l * s


def _boxes(plan, pos, points, lean) -> tuple:
    """
    Return the feet's soles projected along F onto z = 0: per axis (x, y), per foot (lo, hi).

    x: the contact's ends (heel to toe, or one edge twice); y: the sole's width about the
    ankle (3D), unbounded for the sagittal robot (its plane takes lateral moments).
    """
    n = len(pos)
    col = {name: i for i, name in enumerate(plan.channels)}
    half = 0.5 * plan.params.foot.width_m
    boxes_x, boxes_y = [], []
    for foot, side in enumerate(FEET):
        lo_x, lo_z, hi_x, hi_z = points[foot]
        a, b = lo_x - lean[:, 0] * lo_z, hi_x - lean[:, 0] * hi_z
        boxes_x.append((np.minimum(a, b), np.maximum(a, b)))
        if plan.lateral is None:
            boxes_y.append((np.full(n, -np.inf), np.full(n, np.inf)))
        else:
            y = pos[:, col[f'{side}_ankle_y']] - lean[:, 1] * 0.5 * (lo_z + hi_z)
            boxes_y.append((y - half, y + half))
    return boxes_x, boxes_y


def _left_share(plan, t_s, down, target, boxes) -> np.ndarray:
    """Return the left foot's share: 1 or 0 in single support, the rule's in double."""
    share = np.where(down[0], 1.0, 0.0)
    rows = np.flatnonzero(down[0] & down[1])
    weights = load_weights(plan, t_s[rows])
    total = weights[:, 0] + weights[:, 1]
    prefer = np.where(total > 0.0, weights[:, 0] / np.where(total > 0.0, total, 1.0), 0.5)
    lo, hi = np.zeros(len(rows)), np.ones(len(rows))
    for axis, axis_boxes in enumerate(boxes):
        lo, hi = _share_bounds(lo, hi, target[rows, axis],
                               [(box[0][rows], box[1][rows]) for box in axis_boxes])
    share[rows] = np.clip(prefer, np.minimum(lo, hi), np.maximum(lo, hi))
    return share


def _on_sole(ends, u, v, lean) -> np.ndarray:
    """
    Return the 3D point (n, 3) of a foot's contact whose projection along F is (u, v).

    The point of the heel-toe segment ``ends`` (lo_x, lo_z, hi_x, hi_z); a projection beyond
    the segment's ends (a ZMP outside the support) moves it out along x, so that the feet's
    wrenches still add up to the total.
    """
    lo_x, lo_z, hi_x, hi_z = ends
    run = (hi_x - lean[:, 0] * hi_z) - (lo_x - lean[:, 0] * lo_z)
    with np.errstate(divide='ignore', invalid='ignore'):
        sigma = np.where(np.abs(run) > EQUAL_ENDS_M, (u - (lo_x - lean[:, 0] * lo_z)) / run, 0.0)
    sigma = np.clip(sigma, 0.0, 1.0)
    z = lo_z + sigma * (hi_z - lo_z)
    x = lo_x + sigma * (hi_x - lo_x)
    x = x + (u - (x - lean[:, 0] * z))   # 0 on the sole
    return np.column_stack([x, v + lean[:, 1] * z, z])


def foot_loads(plan, t_s, pos, points, force, moment) -> FootLoads:
    """
    Share the ground reaction (force, moment about the origin, (n, 3)) between the feet.

    ``points`` are :func:`~.stability.contact_points` of the samples ``pos`` at ``t_s``; the
    rule is this module's.
    """
    n = len(t_s)
    with np.errstate(divide='ignore', invalid='ignore'):
        lean = force[:, :2] / force[:, 2:]            # (F_x, F_y) / F_z
        target = np.column_stack([-moment[:, 1], moment[:, 0]]) / force[:, 2:]
    down = [~np.isnan(points[foot][0]) for foot in range(2)]
    boxes = _boxes(plan, pos, points, lean)
    share = _left_share(plan, t_s, down, target, boxes)
    cops = []
    for axis, axis_boxes in enumerate(boxes):
        in_air_as_zero = [tuple(np.where(np.isnan(end), 0.0, end) for end in box)
                          for box in axis_boxes]
        cops.append(_cops(share, target[:, axis], in_air_as_zero))
    shares = np.column_stack([share, 1.0 - share])
    free = moment - cross(np.column_stack([target, np.zeros(n)]), force)
    cop = np.full((n, 2, 3), np.nan)
    f_out, m_out = np.zeros((n, 2, 3)), np.zeros((n, 2, 3))
    for foot in range(2):
        point = _on_sole(points[foot], cops[0][foot], cops[1][foot], lean)
        d = down[foot]
        cop[d, foot] = point[d]
        f_out[d, foot] = shares[d, foot, None] * force[d]
        m_out[d, foot] = cross(point[d], f_out[d, foot]) + shares[d, foot, None] * free[d]
    return FootLoads(shares, cop, f_out, m_out)


def joint_efforts(plan, t_s, cartesian: Tuple[np.ndarray, np.ndarray, np.ndarray], joints,
                  points, moving=None, wrench=None) -> np.ndarray:
    """
    Return the joints' torques (n, joints) in ``plan.joint_names`` order (N m).

    Parameters
    ----------
    plan : WalkPlan
        The plan (its URDF, channels, joints, swing schedule).
    t_s : numpy.ndarray
        The sample times.
    cartesian : tuple of numpy.ndarray
        Position, velocity and acceleration of the plan's channels at ``t_s``.
    joints : tuple of numpy.ndarray
        Position, velocity and acceleration (n, joints) of ``plan.joint_names``.
    points : list
        The :func:`~.stability.contact_points` of the samples.
    moving : Motion, optional
        Their :func:`motion_of`, when already computed.
    wrench : Wrench3D, optional
        Their ground reaction of the URDF's bodies, when already computed.

    Returns
    -------
    numpy.ndarray
        The torque each joint's actuator applies (the sign of MuJoCo's generalised forces).

    """
    robot = plan_robot(plan)
    if moving is None:
        jets = {name: Jet(*(a[:, j] for a in joints)) for j, name in enumerate(plan.joint_names)}
        moving = motion_of(robot, plan.channels, *cartesian, jets)
    if wrench is None:
        wrench = robot_wrench(robot, moving)
    loads = foot_loads(plan, t_s, cartesian[0], points, wrench.force_n, wrench.moment_nm)
    ground = {f'{side}_foot': (loads.force_n[:, foot].T, loads.moment_nm[:, foot].T)
              for foot, side in enumerate(FEET)}
    torques = joint_torques(robot, moving, ground)
    return np.column_stack([torques[name] for name in plan.joint_names])
