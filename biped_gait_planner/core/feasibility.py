"""
The planner's checks of a walk: the legs reach every pose, and the robot can execute it.

:func:`check_reach` refuses a walk whose ankle poses no leg reaches; :func:`feasibility`
measures the exact ZMP against the support (x; in a 3D walk also y and the support
polygon) and the joints against their URDF limits on the check grid, and says which rule
the walk breaks first (:class:`Feasibility`, the gate of ``zmp.min_margin_m``).
"""

from dataclasses import dataclass
import math
from typing import Any

import numpy as np

from .body import shipped_body
from .body3d import shipped_robot_3d
from .errors import ParameterError
from .lateral import lateral_support, polygon_outside, support_3d
from .legs import reach
from .stability import contact_points, support
from .walk import FEET


def step_at(plan, t_s) -> int:
    """Return the 1-based swing running at ``t_s``."""
    return max(1, int(np.searchsorted(plan.swing_start_s, t_s, side='right')))


@dataclass(frozen=True)
class Feasibility:
    """
    How far a walk is from what the robot can execute (SPEC 15), on the check grid.

    ``zmp_outside_m`` is the largest distance of the exact ZMP outside the support (<= 0:
    inside everywhere); ``joint_clearance_rad`` the smallest distance of a joint to its URDF
    position limits (< 0: beyond one); ``joint_speed_ratio`` the largest joint speed over its
    URDF velocity limit. ``reason`` says why the walk cannot be executed (None: it can).
    """

    zmp_outside_m: float
    joint_clearance_rad: float
    joint_speed_ratio: float
    reason: str | None = None
    #: A 3D walk's largest distance of the ZMP y outside the lateral support, and of the ZMP
    #: (x, y) outside the support polygon (None: sagittal).
    zmp_outside_y_m: float | None = None
    zmp_outside_polygon_m: float | None = None

    @property
    def min_margin_m(self) -> float:
        """Return the smallest distance of the exact ZMP inside the support: the gate's."""
        worst = self.zmp_outside_m
        if self.zmp_outside_polygon_m is not None:
            worst = max(worst, self.zmp_outside_polygon_m)
        return -worst


def feasibility(plan, samples) -> Feasibility:
    """Return the feasibility figures of the walk and the first rule it breaks."""
    t = samples.t_s
    points = contact_points(plan, t, samples.position)
    sup = support(points) if plan.lateral is None else support_3d(plan, points, samples.position)
    behind = sup.rear_x_m - samples.zmp_x_m
    ahead = samples.zmp_x_m - sup.front_x_m
    outside = np.maximum(behind, ahead)
    i = int(np.argmax(outside))
    reasons = []
    if outside[i] > -plan.params.zmp.min_margin_m:
        double = not (np.isnan(points[0][0][i]) or np.isnan(points[1][0][i]))
        rear = behind[i] >= ahead[i]
        edge = 'rear end' if rear else 'front end'
        where = (f'{outside[i] * 1e3:.0f} mm {"behind" if rear else "ahead of"} the {edge}'
                 if outside[i] > 0.0 else f'only {-outside[i] * 1e3:.1f} mm inside the {edge}')
        reasons.append(f'step {step_at(plan, t[i])}: ZMP {where} of the '
                       f"{'double' if double else 'single'} support [{sup.rear_x_m[i]:.3f}, "
                       f'{sup.front_x_m[i]:.3f}] m at t = {t[i]:.3f} s' + _gate_text(plan))
    outside_y = polygon = None
    if plan.lateral is not None:
        outside_y, polygon, reason = _lateral_feasibility(plan, samples, points)
        reasons += [reason] if reason else []
    limits = {limit.name: limit for limit in (
        shipped_body() if plan.lateral is None else shipped_robot_3d()).joint_limits}
    clearance, speed_ratio = math.inf, 0.0
    for j, name in enumerate(plan.joint_names):
        limit = limits.get(name)
        if limit is None:
            continue
        q, dq = samples.joint_position[:, j], samples.joint_velocity[:, j]
        low, high = q - limit.lower_rad, limit.upper_rad - q
        k = int(np.argmin(np.minimum(low, high)))
        clearance = min(clearance, float(min(low[k], high[k])))
        if min(low[k], high[k]) < 0.0:
            reasons.append(f'step {step_at(plan, t[k])}: {name} {q[k]:.3f} rad at t = '
                           f'{t[k]:.3f} s is outside its URDF limits [{limit.lower_rad:g}, '
                           f'{limit.upper_rad:g}] rad')
        k = int(np.argmax(np.abs(dq)))
        speed_ratio = max(speed_ratio, float(abs(dq[k]) / limit.velocity_rad_s))
        if abs(dq[k]) > limit.velocity_rad_s:
            reasons.append(f'step {step_at(plan, t[k])}: {name} turns at {abs(dq[k]):.1f} '
                           f'rad/s at t = {t[k]:.3f} s, above its URDF limit '
                           f'{limit.velocity_rad_s:g} rad/s')
    return Feasibility(float(outside[i]), clearance, speed_ratio,
                       reasons[0] if reasons else None, outside_y, polygon)


def _lateral_feasibility(plan, samples, points):
    """
    Return a 3D walk's largest ZMP outside the lateral support, the polygon, and why.

    The ZMP y's distance beyond the lateral support's y extent, the ZMP (x, y)'s beyond the
    support polygon, and why the walk is infeasible (None: it is not).
    """
    t, allowed = samples.t_s, -plan.params.zmp.min_margin_m
    lo, hi, (left, right) = lateral_support(plan, points, samples.position)
    beside = np.maximum(lo - samples.zmp_y_m, samples.zmp_y_m - hi)
    polygon = polygon_outside(plan, points, samples.position, samples.zmp_x_m, samples.zmp_y_m)
    i, k = int(np.argmax(beside)), int(np.argmax(polygon))
    figures = (float(beside[i]), float(polygon[k]))
    if beside[i] > allowed:
        side = 'right' if samples.zmp_y_m[i] < 0.5 * (lo[i] + hi[i]) else 'left'
        where = (f'{beside[i] * 1e3:.0f} mm {side} of' if beside[i] > 0.0 else
                 f'only {-beside[i] * 1e3:.1f} mm inside the {side} edge of')
        return figures + (
            f'step {step_at(plan, t[i])}: lateral ZMP {where} the '
            f"{'double' if left[i] and right[i] else 'single'} support [{lo[i]:.3f}, "
            f'{hi[i]:.3f}] m (y) at t = {t[i]:.3f} s' + _gate_text(plan),)
    if polygon[k] > allowed:
        where = (f'{polygon[k] * 1e3:.0f} mm outside' if polygon[k] > 0.0 else
                 f'only {-polygon[k] * 1e3:.1f} mm inside an edge of')
        return figures + (
            f'step {step_at(plan, t[k])}: ZMP ({samples.zmp_x_m[k]:.3f}, '
            f'{samples.zmp_y_m[k]:.3f}) m {where} the '
            f"{'double' if left[k] and right[k] else 'single'} support polygon at t = "
            f'{t[k]:.3f} s' + _gate_text(plan),)
    return figures + (None,)


def _gate_text(plan) -> str:
    """Return the rule a ZMP refusal names: the gate, and the schedule when it has no room."""
    text = f' (zmp.min_margin_m = {plan.params.zmp.min_margin_m:g}'
    if plan.step_times.heel_off_s == 0.0:
        text += ("; with timing.contact_overlap_s = 0, the paper's schedule, the support "
                 'pinches to one edge at every contact change')
    return text + ')'


def check_reach(plan: Any, t: np.ndarray, pos: np.ndarray) -> float:
    """Raise ParameterError when a leg cannot reach a pose; return the longest distance."""
    leg = plan.params.leg
    farthest_m = 0.0
    legs_m = leg.thigh_length_m + leg.shank_length_m
    shortest_m = abs(leg.thigh_length_m - leg.shank_length_m)
    for foot, name in enumerate(FEET):
        r = reach(pos[:, 6], pos[:, 7], pos[:, 3 * foot], pos[:, 3 * foot + 1])
        if plan.lateral is not None:  # from the hip joint, hip_width / 2 beside the hip
            side = 0.5 * leg.hip_width_m * (1.0 if foot == 0 else -1.0)
            r = np.hypot(r, pos[:, 9 + foot] - pos[:, 11] - side)
        i = int(np.argmax(r))
        if r[i] >= legs_m - 1e-6 or not np.isfinite(r).all():
            step = int(np.searchsorted(plan.swing_start_s, t[i], side='right'))
            raise ParameterError(
                'leg.thigh_length_m', leg.thigh_length_m,
                f'legs must reach every planned ankle pose: the {name} hip-ankle distance '
                f'{r[i]:.4f} m at t = {t[i]:.3f} s (step {step}) needs thigh + shank > '
                f'{r[i]:.4f} m (now {legs_m:.4f} m)')
        j = int(np.argmin(r))
        if r[j] <= shortest_m + 1e-6:
            raise ParameterError(
                'leg.shank_length_m', leg.shank_length_m,
                f'legs must reach every planned ankle pose: the {name} hip-ankle distance '
                f'{r[j]:.4f} m at t = {t[j]:.3f} s is below |thigh - shank|')
        farthest_m = max(farthest_m, float(r[i]))
    return farthest_m
