"""
The assembly of a walk from its footholds: swings, feet tracks, hip, the ZMP fit and the checks.

Both ways of choosing footholds end here: the walk to a goal (:mod:`.planner`) and the walk
of strides (:mod:`.strides`, a velocity walk). Footholds are the rear and the front foot at the
start, then each swing's landing (a sagittal walk's last swing lands beside the last foothold
instead: ``landings`` names each swing's). :func:`assemble` plans each swing
(:mod:`.swings`), joins them into feet tracks, lays the hip (SPEC 6) and fits it to the ZMP
(:mod:`.zmp_hip`), then checks reach, the inverse kinematics and feasibility.
"""

from typing import Any, List, Sequence, Tuple

import numpy as np
from scipy.interpolate import PPoly

from . import interpolation as ip
from .body import shipped_body
from .boundary import BoundaryState
from .detour import around_stance
from .errors import PlanningError
from .feasibility import check_reach, feasibility, step_at
from .lateral import LateralTracks, lead_in, LEAD_IN_S, TIME_DIGITS
from .params import GaitParams
from .phases import StepTimes
from .step import foot_geometry, Foothold, periodic_hip
from .swings import plan_swing
from .terrain import Ground
from .walk import FEET, FootTrack, WalkPlan
from .zmp_hip import fit_hip

#: hip.mode zmp: the hip comes to rest this long after the last foot is flat (it decelerates
#: with the ZMP inside the feet side by side).
STOP_SETTLE_S = 0.5
#: The feasibility check's samples are kept for the figures up to this many (20 s of walk):
#: a 500-step walk's would hold 30 MB for as long as the plan lives.
KEEP_CHECK_SAMPLES = 4000
#: The hip's (x, z) states at t = 0: each (position, velocity, acceleration).
HipStart = Tuple[Sequence[float], Sequence[float]]


def feet_tracks(params: GaitParams, footholds: Sequence[Foothold],
                swings: Sequence[Tuple[Any, float]], swing_feet: Sequence[int], duration_s: float,
                start: BoundaryState | None) -> List[FootTrack]:
    """Assemble both feet over [0, duration] from ``swings`` ((swing, x0_m) each)."""
    g = foot_geometry(params)
    times = StepTimes.of(params.timing)
    tracks = []
    for foot in range(2):
        pieces, pivots = [], []
        t = 0.0
        if start is not None and FEET[foot] != start.rear_foot:
            tail = start.front_tail_s
            pieces.append((start.front_x, start.front_z, start.front_pitch))
            if start.front_pivot is not None:
                pivots.append(FootTrack.pivot_row(0.0, start.front_pivot_end_s,
                                                  start.front_pivot))
            t = tail
            hold = start.front
        else:
            hold = footholds[0] if foot == swing_feet[0] else footholds[1]
        for s, (swing, x0) in enumerate(swings):
            if swing_feet[s] != foot:
                continue
            t0 = times.start_s(s)
            if t0 > t:
                ax, az = g.flat_ankle(hold.x_m, hold.height_m, hold.slope_rad)
                pieces.append((ip.constant(t, t0, ax), ip.constant(t, t0, az),
                               ip.constant(t, t0, hold.slope_rad)))
            pieces.append((ip.shifted(swing.x, t0, x0), ip.shifted(swing.z, t0),
                           ip.shifted(swing.pitch, t0)))
            for a, b, pivot in swing.pivots:
                pivots.append(FootTrack.pivot_row(t0 + a, t0 + b, pivot, x0))
            t = t0 + swing.knots.window_end_s
            hold = footholds[min(s + 2, len(footholds) - 1)]
        if duration_s > t + 1e-12:
            ax, az = g.flat_ankle(hold.x_m, hold.height_m, hold.slope_rad)
            pieces.append((ip.constant(t, duration_s, ax), ip.constant(t, duration_s, az),
                           ip.constant(t, duration_s, hold.slope_rad)))
        tracks.append(FootTrack.from_pieces(pieces, pivots))
    return tracks


def sagittal_hip(params: GaitParams, footholds: Sequence[Foothold], num_swings: int,
                 step_length_m: float, duration_s: float,
                 hip_start: HipStart) -> Tuple[PPoly, PPoly, PPoly]:
    """Hip x, z, pitch over the walk: start join, periodic steps, end join (SPEC 6)."""
    t = StepTimes.of(params.timing)
    # The ZMP hip needs a C2 hip z (its acceleration is in the ZMP); its x is replaced.
    zmp = params.hip.mode == 'zmp' and not params.hip.optimize_offsets
    method = 3 if zmp else params.walk.method
    if zmp:   # only the hip z is used; offsets inside (0, D/2) keep the periodic x defined
        half = 0.5 * params.step.length_m
        params = params.with_overrides({
            'walk.method': 3, 'hip.liftoff_offset_m': min(params.hip.liftoff_offset_m, 0.8 * half),
            'hip.touchdown_offset_m': min(params.hip.touchdown_offset_m, 0.8 * half)})
    per = periodic_hip(params, step_length_m)
    anchor_t, anchor_x = t.period_s, footholds[1].x_m
    t_a = t.period_s
    # The last swing keeps the periodic hip through its toe-off, then the hip comes to rest.
    t_b = t.start_s(num_swings - 1) + t.double_support_end_s
    # Terrain: the hip rises with the support foot (zero on level ground).
    base_t = [0.0] + [t.start_s(s) + t.single_support_middle_s
                      for s in range(num_swings)] + [duration_s]
    base_h = [0.5 * (footholds[0].height_m + footholds[1].height_m)] + \
        [footholds[s + 1].height_m for s in range(num_swings)] + [footholds[-1].height_m]
    if any(base_h):
        baseline = ip.interpolate(base_t, base_h, 3 if method == 3 else 2, 'rest')
    else:
        baseline = ip.constant(0.0, duration_s, 0.0)
    z_rest = params.hip.min_height_m
    x_end = (end_x(footholds, num_swings), 0.0, 0.0)
    z_end = (z_rest, 0.0, 0.0)
    b0 = [float(baseline(0.0, n)) for n in range(3)]
    x0, z0 = hip_start
    z0 = tuple(z0[n] - b0[n] for n in range(3))
    if num_swings >= 2:
        xa, za = per.state(t_a, anchor_t, anchor_x)
        xb, zb = per.state(t_b, anchor_t, anchor_x)
        x_pieces = [ip.join(0.0, x0, t_a, xa, method)]
        z_pieces = [ip.join(0.0, z0, t_a, za, method)]
        if t_b > t_a:
            x_pieces.append(per.x(t_a, t_b, anchor_t, anchor_x))
            z_pieces.append(per.z(t_a, t_b, anchor_t))
        x_pieces.append(ip.join(t_b, xb, duration_s, x_end, method))
        z_pieces.append(ip.join(t_b, zb, duration_s, z_end, method))
        hip_x, hip_z = ip.concatenate(x_pieces), ip.concatenate(z_pieces)
    else:
        hip_x = ip.join(0.0, x0, duration_s, x_end, method)
        hip_z = ip.join(0.0, z0, duration_s, z_end, method)
    hip_z = ip.merge([hip_z, baseline])
    hip_z = PPoly.construct_fast(hip_z.c.sum(axis=-1), hip_z.x, extrapolate=False)
    return hip_x, hip_z, ip.constant(0.0, duration_s, 0.0)


def end_x(footholds: Sequence[Foothold], num_swings: int) -> float:
    """Return the x of the feet's middle at the end: the last foothold's, side by side."""
    if len(footholds) <= num_swings + 1:
        return footholds[-1].x_m
    return 0.5 * (footholds[-1].x_m + footholds[-2].x_m)   # every landing a foothold


def assemble(params: GaitParams, request: dict[str, Any], start: BoundaryState | None,
             hip_start: HipStart, ground: Ground, footholds: Sequence[Foothold],
             swing_feet: Sequence[int], landings: Sequence[Foothold], num_steps: int,
             step_length_m: float, initial_margin_m: float | None = None,
             leads_in: bool | None = None) -> WalkPlan:
    """
    Return the checked walk on ``footholds`` (each swing's foot in ``swing_feet``).

    ``start`` is the BoundaryState taken over (None: from rest), ``hip_start`` the hip's
    (x, z) states at t = 0, ``ground`` the walk's :class:`~.terrain.Ground`; ``landings``
    each swing's landing foothold (its y and heading in a 3D walk); ``step_length_m`` the
    mean step, for the periodic hip the ZMP fit starts from. A walk from rest stands
    :data:`~.lateral.LEAD_IN_S` before its first swing if ``leads_in`` (None: a 3D walk does,
    shifting its weight over the stance foot; the sagittal walk starts at once, as the
    paper's): the hip fit then has the time to bring the ZMP where the first single support
    needs it.

    Raises
    ------
    PlanningError
        When a swing, the reach, the inverse kinematics or the ZMP margin fails (names the
        step), unless ``walk.allow_infeasible``.

    """
    geometry = foot_geometry(params)
    num_swings = len(swing_feet)
    duration = StepTimes.of(params.timing).walk_duration_s(num_swings)
    if params.hip.mode == 'zmp':
        duration += STOP_SETTLE_S
    swings, sinks, slips = [], [], []
    for s in range(num_swings):
        swing, (sink, slip) = plan_swing(params, ground, footholds, s, geometry)
        swings.append(swing)
        sinks.append(sink)
        slips.append(slip)
    tracks = feet_tracks(params, footholds, swings, swing_feet, duration, start)
    hip = sagittal_hip(params, footholds, num_swings, step_length_m, duration, hip_start)
    lateral = None
    lead = LEAD_IN_S if start is None and (params.walk.lateral if leads_in is None else
                                           leads_in) else 0.0
    if lead:
        tracks, hip = lead_in(tracks, hip, lead)
        duration = round(duration + lead, TIME_DIGITS)   # as the delayed tracks' end
    if params.walk.lateral:
        lateral = LateralTracks.of(params, footholds, swing_feet, landings, duration, lead)
        tracks, lateral = around_stance(params, tracks, lateral, footholds, swing_feet, lead)
    report = {'max_sink_m': float(max(sinks)), 'max_slip_m': float(max(slips))}
    plan = WalkPlan(params=params, request=request, footholds=footholds, swing_feet=swing_feet,
                    tracks=tracks, hip=hip, duration_s=duration, num_steps=num_steps,
                    ground=ground, check_report=report, initial_margin_m=initial_margin_m,
                    lateral=lateral, lead_s=lead)
    if params.walk.lateral:
        plan = _fit_lateral(plan, start, hip_start, footholds)
    elif params.hip.mode == 'zmp' and not params.hip.optimize_offsets:
        hip_x, = fit_hip(plan, hip_start[0], footholds[-1].x_m, shipped_body(),
                         params.zmp.model == 'multibody')
        plan = plan.with_hip_x(hip_x)
    t_check = plan.check_times_s()
    plan.max_reach_m = check_reach(plan, t_check, plan.positions(t_check))
    samples = plan.sample(t_check, efforts=False)
    bad = np.argwhere(~np.isfinite(samples.joint_position))
    if len(bad):   # NaN joints: a guard (the reach check above refuses what no leg reaches)
        k, j = bad[0]
        raise PlanningError(f'step {step_at(plan, t_check[k])}: no {plan.joint_names[j]} '
                            f'angle holds the planned foot pose at t = {t_check[k]:.3f} s '
                            "(the leg's inverse kinematics has no answer there)")
    if len(t_check) <= KEEP_CHECK_SAMPLES:   # for the figures (dropped once they are made)
        plan._check_samples = samples
    plan.feasibility = feasibility(plan, samples)
    plan.infeasibility = plan.feasibility.reason
    if plan.infeasibility is not None and not params.walk.allow_infeasible:
        raise PlanningError(plan.infeasibility + ' (walk.allow_infeasible:=true plans it anyway)')
    return plan


def _fit_lateral(plan: WalkPlan, start: BoundaryState | None, hip_start: HipStart,
                 footholds: Sequence[Foothold]) -> WalkPlan:
    """Return the 3D walk of a planned sagittal one: its hip x and y fitted together."""
    params = plan.params
    rest = plan.lateral
    y0 = (float(rest.hip_y(0.0)), 0.0, 0.0) if start is None or start.hip_y is None \
        else start.hip_y
    end_y = float(rest.feet_y[0](plan.duration_s) + rest.feet_y[1](plan.duration_s)) * 0.5
    guess = ip.join(0.0, y0, plan.duration_s, (end_y, 0.0, 0.0), 3)
    plan = plan.with_lateral(rest.with_hip_y(guess))
    hip_x, hip_y = fit_hip(plan, hip_start[0], end_x(footholds, plan.num_swings), shipped_body(),
                           params.zmp.model == 'multibody', lateral=(y0, end_y))
    return plan.with_hip_x(hip_x).with_lateral(rest.with_hip_y(hip_y))
