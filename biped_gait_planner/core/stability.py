"""
ZMP, support and stability margins of a walk (SPEC 8, 15).

The contact points of both feet from the swing schedule, the support line through them, the
ZMP of the ``zmp.model`` on it and the single- and double-support margins. The hip offsets
that maximise the margins are chosen by the planner (:func:`~.planner.optimize_offsets`).
"""

from dataclasses import dataclass

import numpy as np

from .body import shipped_body
from .dynamics import body_wrench, multibody_wrench, zmp_on_line
from .phases import StepTimes
from .step import foot_geometry, rolls


@dataclass(frozen=True)
class Stability:
    """Stability of a walk: signed ZMP distances to the support ends (positive inside)."""

    margin_m: float
    double_support_margin_m: float
    liftoff_offset_m: float
    touchdown_offset_m: float
    initial_margin_m: float | None = None


def zmp_x(params, pos, acc, leg_states, support):
    """
    Return the ZMP x of the ``zmp.model`` on the support line (SPEC 15).

    ``pos`` and ``acc`` are (n, 9) in CARTESIAN_CHANNELS order; ``leg_states`` the two
    :class:`LegState` of the left and right leg; ``support`` the :class:`Support` at the same
    times. ``multibody`` is the exact reaction of the URDF's rigid bodies, ``point`` one mass
    at the hip.
    """
    hip = ((pos[:, 6], pos[:, 7]), (acc[:, 6], acc[:, 7]))
    if params.zmp.model == 'point':
        wrench = body_wrench(1.0, hip[0][0], hip[0][1], hip[1][0], hip[1][1])
    else:
        wrench = multibody_wrench(shipped_body(), hip, (pos[:, 8], 0.0, acc[:, 8]), leg_states)
    return zmp_on_line(wrench, support.rear_x_m, support.rear_z_m, support.slope)


@dataclass(frozen=True)
class Support:
    """
    The support at each sample: its rear-most and front-most contact points (SPEC 15).

    The ZMP is taken on the line through them (the sole on one flat foot, rear toe to front
    heel in double support, the tread or patch under a flat foot); a single point gives the
    horizontal line through it.
    """

    rear_x_m: np.ndarray
    rear_z_m: np.ndarray
    front_x_m: np.ndarray
    front_z_m: np.ndarray

    @property
    def slope(self) -> np.ndarray:
        """Return the slope dz/dx of the support line (0 where it is one point)."""
        dx = self.front_x_m - self.rear_x_m
        wide = dx > 1e-9
        return np.where(wide, (self.front_z_m - self.rear_z_m) / np.where(wide, dx, 1.0), 0.0)

    def distance(self, zmp_x_m) -> np.ndarray:
        """Return the signed distance of ``zmp_x_m`` to the nearer end (positive inside)."""
        return np.minimum(zmp_x_m - self.rear_x_m, self.front_x_m - zmp_x_m)


def contact_points(plan, t_s, position):
    """
    Return per foot the (lo_x, lo_z, hi_x, hi_z) of its ground contact (NaN in the air).

    A flat foot touches from heel to toe, a foot in toe-off (heel-off to toe-off) at its toe,
    in heel strike (heel strike to foot flat) at its heel; the phases come from the swing
    schedule (:class:`~.phases.StepTimes`). A step back or a turned one does not roll its
    foot (:func:`~.step.rolls`): it touches flat in those phases (:func:`foot_rolls`).
    """
    t = t_s
    times = StepTimes.of(plan.params.timing)
    g = foot_geometry(plan.params)
    start = plan.request.get('start')
    out = []
    for foot in range(2):
        col = 3 * foot
        x, z, p = (position[:, col + i] for i in range(3))
        toe = g.toe(x, z, p)
        heel = g.heel(x, z, p)
        lo = [heel[0].copy(), heel[1].copy()]
        hi = [toe[0].copy(), toe[1].copy()]
        own = np.flatnonzero(np.asarray(plan.swing_feet) == foot)
        starts = plan.swing_start_s[own]
        idx = np.searchsorted(starts, t, side='right') - 1
        tau = np.where(idx >= 0, t - starts[np.maximum(idx, 0)], -1.0) if len(starts) else \
            np.full(len(t), -1.0)
        eps = 1e-9
        toe_off = (tau >= times.heel_off_s) & (tau <= times.double_support_end_s + eps)
        air = (tau > times.double_support_end_s + eps) & (tau < times.period_s - eps)
        strike = (tau >= times.period_s - eps) & (tau < times.foot_flat_s - eps)
        if len(own):
            rolling = np.array([foot_rolls(plan, s) for s in own]).reshape(-1, 2)
            toe_off &= rolling[np.maximum(idx, 0), 0] | (idx < 0)
            strike &= rolling[np.maximum(idx, 0), 1] | (idx < 0)
        if start is not None and ('left', 'right')[foot] != start['rear_foot'] and \
                start.get('front_rolls', True):   # (a flat landing is down whole)
            tail = float(start.get('front_flat_s') or start['front_x']['x'][-1])
            strike |= (idx < 0) & (t <= tail)
        for i in range(2):
            lo[i][toe_off] = toe[i][toe_off]
            hi[i][strike] = heel[i][strike]
            lo[i][air] = np.nan
            hi[i][air] = np.nan
        out.append((lo[0], lo[1], hi[0], hi[1]))
    return out


def foot_rolls(plan, s: int) -> tuple:
    """
    Return whether swing ``s``'s foot rolls over its toe and over its heel (else: flat).

    A step back or a turned one does not (:func:`~.step.rolls`); a step ahead or in place
    does, by angles that a short swing scales down (to 0 in place, where the contact model
    keeps the toe and the heel edges: the support it counts on is never more than the foot's).
    """
    holds = plan.footholds
    return rolls(holds[s], holds[min(s + 2, len(holds) - 1)],
                 holds[s + 3] if s + 3 < len(holds) else None)


def support(points) -> Support:
    """Return the :class:`Support` of both feet's :func:`contact_points`."""
    (llx, llz, lhx, lhz), (rlx, rlz, rhx, rhz) = points
    rear_left = np.isnan(rlx) | (llx <= rlx)
    front_left = np.isnan(rhx) | (lhx >= rhx)
    return Support(np.where(rear_left, llx, rlx), np.where(rear_left, llz, rlz),
                   np.where(front_left, lhx, rhx), np.where(front_left, lhz, rhz))


def contact_intervals(plan, samples):
    """Return per foot the (lo, hi) x of its ground contact at each sample (NaN in the air)."""
    return [(lo_x, hi_x) for lo_x, _, hi_x, _ in
            contact_points(plan, samples.t_s, samples.position)]


def stability(plan, samples) -> Stability:
    """Return the single- and double-support margins of the sampled walk (SPEC 15)."""
    points = contact_points(plan, samples.t_s, samples.position)
    left, right = ~np.isnan(points[0][0]), ~np.isnan(points[1][0])
    distance = support(points).distance(samples.zmp_x_m)
    single = left ^ right
    double = left & right
    hip = plan.params.hip
    scale = plan.footholds[-1].x_m - plan.footholds[-2].x_m if plan.num_steps else 0.0
    scale = scale / plan.params.step.length_m if scale else 1.0
    return Stability(
        margin_m=float(distance[single].min()) if single.any() else float('nan'),
        double_support_margin_m=float(distance[double].min()) if double.any() else float('nan'),
        liftoff_offset_m=hip.liftoff_offset_m * scale,
        touchdown_offset_m=hip.touchdown_offset_m * scale)
