"""ZMP, support interval, stability margins and the hip offsets that maximise them (SPEC 8)."""

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from .errors import ParameterError, PlanningError
from .step import foot_geometry

GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True)
class Stability:
    """Stability of a walk: signed ZMP distances to the support ends (positive inside)."""

    margin_m: float
    double_support_margin_m: float
    liftoff_offset_m: float
    touchdown_offset_m: float
    initial_margin_m: float = None


@dataclass(frozen=True)
class OffsetResult:
    """Hip offsets chosen by :func:`optimize_offsets` and the margins before and after."""

    liftoff_offset_m: float
    touchdown_offset_m: float
    margin_m: float
    initial_margin_m: float


def zmp_x(params, pos, acc, leg_states):
    """
    Return the ZMP x of the ``zmp.model`` (``point`` or ``multibody``).

    ``pos`` and ``acc`` are (n, 9) in CARTESIAN_CHANNELS order; ``leg_states`` the two
    :class:`LegState` of the left and right leg.
    """
    hx, hz, ahx, ahz = pos[:, 6], pos[:, 7], acc[:, 6], acc[:, 7]
    if params.zmp.model == 'point':
        return hx - hz * ahx / (ahz + GRAVITY_M_S2)
    m = params.mass
    l1 = params.leg.thigh_length_m
    bodies = [(m.trunk_kg, hx, hz, ahx, ahz)]
    for foot, state in enumerate(leg_states):
        a, da, dda = state.hip
        sa, ca = np.sin(a), np.cos(a)
        kx, kz = hx - l1 * sa, hz - l1 * ca
        akx = ahx + l1 * (sa * da * da - ca * dda)
        akz = ahz + l1 * (ca * da * da + sa * dda)
        col = 3 * foot
        ax, az, aax, aaz = pos[:, col], pos[:, col + 1], acc[:, col], acc[:, col + 1]
        bodies += [(m.thigh_kg, 0.5 * (hx + kx), 0.5 * (hz + kz), 0.5 * (ahx + akx),
                    0.5 * (ahz + akz)),
                   (m.shank_kg, 0.5 * (kx + ax), 0.5 * (kz + az), 0.5 * (akx + aax),
                    0.5 * (akz + aaz)),
                   (m.foot_kg, ax, az, aax, aaz)]
    num = sum(mass * (x * (ddz + GRAVITY_M_S2) - z * ddx) for mass, x, z, ddx, ddz in bodies)
    den = sum(mass * (ddz + GRAVITY_M_S2) for mass, _, _, _, ddz in bodies)
    return num / den


def contact_intervals(plan, samples):
    """
    Return per foot the (lo, hi) x of its ground contact at each sample (NaN in the air).

    A flat foot touches from heel to toe, a foot in toe-off at its toe, in heel strike at
    its heel; the phases come from the swing schedule.
    """
    t = samples.t_s
    timing = plan.params.timing
    g = foot_geometry(plan.params)
    start = plan.request.get('start')
    out = []
    for foot in range(2):
        col = 3 * foot
        x, z, p = (samples.position[:, col + i] for i in range(3))
        toe, _ = g.toe(x, z, p)
        heel, _ = g.heel(x, z, p)
        lo, hi = heel.copy(), toe.copy()
        starts = plan.swing_start_s[np.asarray(plan.swing_feet) == foot]
        idx = np.searchsorted(starts, t, side='right') - 1
        tau = np.where(idx >= 0, t - starts[np.maximum(idx, 0)], -1.0) if len(starts) else \
            np.full(len(t), -1.0)
        eps = 1e-9
        toe_off = (tau >= 0) & (tau <= timing.double_support_s + eps)
        air = (tau > timing.double_support_s + eps) & (tau < timing.step_period_s - eps)
        strike = (tau >= timing.step_period_s - eps) & (
            tau < timing.step_period_s + timing.double_support_s - eps)
        if start is not None and ('left', 'right')[foot] != start['rear_foot']:
            tail = float(start['front_x']['x'][-1])
            strike |= (idx < 0) & (t <= tail)
        lo[toe_off] = toe[toe_off]
        hi[strike] = heel[strike]
        lo[air] = np.nan
        hi[air] = np.nan
        out.append((lo, hi))
    return out


def stability(plan, samples) -> Stability:
    """Return the single- and double-support margins of the sampled walk."""
    (lo_l, hi_l), (lo_r, hi_r) = contact_intervals(plan, samples)
    zmp = samples.zmp_x_m
    left, right = ~np.isnan(lo_l), ~np.isnan(lo_r)
    with np.errstate(invalid='ignore'):
        lo = np.fmin(lo_l, lo_r)
        hi = np.fmax(hi_l, hi_r)
        distance = np.minimum(zmp - lo, hi - zmp)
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


def optimize_offsets(params, start_x_m=0.0, goal_x_m=None, start=None) -> OffsetResult:
    """
    Choose x_sd, x_ed in (0, D_s / 2) that maximise the single-support margin (Eq. 5).

    A coarse grid over the open square, then Nelder-Mead from its best point; offsets whose
    walk cannot be planned count as infinitely bad.
    """
    from .walk import plan_walk
    base = params.with_overrides({'hip.optimize_offsets': False})
    if base.terrain.type == 'level' and goal_x_m is None and start is None:
        base = base.with_overrides({'walk.num_steps': min(base.walk.num_steps, 3)})
    half = 0.5 * base.step.length_m

    def margin(offsets):
        x_sd, x_ed = offsets
        if not (0.0 < x_sd < half and 0.0 < x_ed < half):
            return -np.inf
        try:
            trial = base.with_overrides({'hip.liftoff_offset_m': float(x_sd),
                                         'hip.touchdown_offset_m': float(x_ed)})
            return plan_walk(trial, start_x_m, goal_x_m, start).stability.margin_m
        except (ParameterError, PlanningError):
            return -np.inf

    initial = margin((base.hip.liftoff_offset_m, base.hip.touchdown_offset_m))
    grid = np.linspace(0.1, 0.9, 5) * half
    candidates = [(margin((a, b)), a, b) for a in grid for b in grid]
    best = max(candidates)
    result = minimize(lambda v: -margin(v), x0=[best[1], best[2]], method='Nelder-Mead',
                      options={'xatol': 1e-4, 'fatol': 1e-6, 'initial_simplex': [
                          [best[1], best[2]], [best[1] + 0.1 * half, best[2]],
                          [best[1], best[2] + 0.1 * half]]})
    x_sd, x_ed = (result.x if -result.fun >= best[0] else (best[1], best[2]))
    final = max(-result.fun, best[0])
    if not final > initial:
        x_sd, x_ed, final = base.hip.liftoff_offset_m, base.hip.touchdown_offset_m, initial
    return OffsetResult(float(x_sd), float(x_ed), float(final), float(initial))
