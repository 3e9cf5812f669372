"""
A hip x that puts the ZMP where the feet are (``hip.mode: zmp``, issue 11, SPEC 15).

The ZMP must follow the support: over the stance foot from heel to toe in single support,
from the rear toe to the front heel in double support, and it must pass the point two
supports share at each contact change (the stance toe at heel strike, the front heel at foot
flat). The reference is the piecewise-linear path through those points; where two supports
share an interval (standing, the last step's landing) it passes its middle.

For a given hip z(t) and leg motion the ZMP on the support line is linear in the hip x, so
the hip x is a C2 cubic B-spline fitted by equality-constrained linear least squares (scipy):
the position, velocity and acceleration are fixed at both ends (the streamed state at a
takeover or rest at the start, rest over the feet at the end). The legs' share of the ground
reaction depends on the hip through the inverse kinematics; it is taken from the previous
solution and the fit repeated (the two-stage idea of Kajita et al. 2003), a few times.
"""

import functools

import numpy as np
from scipy import sparse
from scipy.interpolate import BSpline, PPoly
from scipy.linalg import cho_solve_banded, cholesky_banded

from .dynamics import body_wrench, GRAVITY_M_S2, multibody_wrench
from .errors import PlanningError
from .stability import contact_points, support
from .walk import leg_states

#: Spacing of the hip spline's knots.
KNOT_INTERVAL_S = 0.025
#: Knots of the feet closer than this to one kept are dropped (the fit needs samples between).
MIN_KNOT_GAP_S = 0.01
#: Design matrices kept for re-plans, of walks up to BASIS_CACHE_MAX_SAMPLES fit samples
#: (20 s; about 0.6 MB each): a 500-step walk's would be 13 MB.
BASIS_CACHE_SIZE = 8
BASIS_CACHE_MAX_SAMPLES = 4000
#: The ZMP reference reaches zmp.margin_m inside the support this soon after (and before) a
#: contact event.
MARGIN_RAMP_S = 0.05
#: Fit samples this close to a contact event weigh EVENT_WEIGHT (the others 1).
EVENT_WINDOW_S = 0.03
EVENT_WEIGHT = 4.0
#: Spacing of the times the ZMP is fitted at.
FIT_INTERVAL_S = 0.005
#: Fits: the first moves the trunk and a share of the legs with the hip, each later one adds
#: the rest of the legs' reaction from the fit before.
ITERATIONS = 4
#: Relative weight of the jerk penalty that keeps the spline smooth between samples.
JERK_WEIGHT = 1e-8


def _basis(knots, degree, x, order):
    """
    Return the sparse design matrix of the ``order``-th derivative of the B-spline basis.

    The derivative of sum c_i B_{i,k} is sum k (c_{i+1} - c_i) / (t_{i+k+1} - t_{i+1})
    B_{i+1,k-1} on the knots t[1:-1] (de Boor); applied ``order`` times to the identity.
    """
    n = len(knots) - degree - 1
    operator = sparse.identity(n, format='csr')
    t, k = knots, degree
    for _ in range(order):
        m = len(t) - k - 1
        span = t[k + 1:m + k] - t[1:m]
        scale = np.divide(k, span, out=np.zeros_like(span), where=span > 0.0)
        operator = sparse.diags([-scale, scale], [0, 1], shape=(m - 1, m), format='csr') @ operator
        t, k = t[1:-1], k - 1
    return BSpline.design_matrix(x, t, k) @ operator


def _knots(plan):
    """
    Return the hip spline's knots: at every knot of the feet, and evenly between them.

    The feet's knots are double with methods 1 and 2, whose feet accelerations jump there:
    the hip's acceleration may then jump too and cancel the ZMP's jump (the hip is C1 there,
    as the methods are); with method 3 the hip is C2 everywhere.
    """
    duration = plan.duration_s
    events = []
    for t in plan.event_times().tolist():
        if MIN_KNOT_GAP_S < t < duration - MIN_KNOT_GAP_S and (
                not events or t - events[-1] > MIN_KNOT_GAP_S):
            events.append(t)
    events = np.asarray(events)
    # Between two knots of the feet, evenly spaced knots at most KNOT_INTERVAL_S apart: no
    # knot interval is much shorter than the others (it would hold too few fit samples).
    ends = np.concatenate([[0.0], events, [duration]])
    pieces = np.maximum(1, np.ceil(np.diff(ends) / KNOT_INTERVAL_S - 1e-9).astype(int))
    phase = np.repeat(np.arange(len(pieces)), pieces)
    j = np.arange(pieces.sum()) - np.repeat(np.cumsum(pieces) - pieces, pieces)
    inner = np.append(ends[:-1][phase] + np.diff(ends)[phase] * j / pieces[phase], duration)
    if plan.params.walk.method != 3:
        inner = np.sort(np.concatenate([inner, events]))
    return np.concatenate([[0.0] * 3, inner, [duration] * 3])


@functools.lru_cache(maxsize=BASIS_CACHE_SIZE)
def _bases(knots_bytes, t_bytes):
    """
    Return the design rows of x and of its first three derivatives at the fit times, banded.

    A cubic B-spline has at most four basis functions non-zero at a time: row i of each
    design matrix is ``values[i]`` (4,) in the columns ``first[i]`` to ``first[i] + 3``.
    Returns (first (n,), four (n, 4) arrays: orders 0 to 3). Cached (read only): walks of
    the same timing and step count share their knots and fit times, so a re-plan (a new goal
    of the same length, a takeover) builds them once.
    """
    knots, t = np.frombuffer(knots_bytes), np.frombuffer(t_bytes)
    n = len(knots) - 4
    first = np.clip(np.searchsorted(knots, t, side='right') - 4, 0, n - 4)
    bands = []
    for order in range(4):
        matrix = _basis(knots, 3, t, order).tocoo()
        column = matrix.col - first[matrix.row]
        if column.size and (column.min() < 0 or column.max() > 3):
            raise PlanningError('the ZMP hip fit: the spline basis is not banded (hip.mode zmp)')
        values = np.zeros((len(t), 4))
        np.add.at(values, (matrix.row, column), matrix.data)
        bands.append(values)
    return first, tuple(bands)


def _times(rows, first, coefficients):
    """Return ``design @ coefficients`` for banded design rows."""
    return sum(rows[:, k] * coefficients[first + k] for k in range(4))


def _transposed_times(rows, first, values, n):
    """Return ``design.T @ values`` (n,) for banded design rows."""
    return sum(np.bincount(first + k, weights=rows[:, k] * values, minlength=n)
               for k in range(4))


def _normal_band(rows, first, n):
    """Return ``design.T @ design`` in the upper banded form of scipy.linalg, (4, n)."""
    band = np.zeros((4, n))
    for p in range(4):
        for q in range(p, 4):
            band[3 - (q - p)] += np.bincount(first + q, weights=rows[:, p] * rows[:, q],
                                             minlength=n)
    return band


def _end_coefficients(knots, start, end_x_m):
    """
    Return B-spline coefficients that are zero but for the three at each end.

    Those fix (x, x', x'') exactly: ``start`` at t = 0, rest at ``end_x_m`` at the end (the
    three last coefficients equal, so the velocity and acceleration there are exactly 0).
    """
    n = len(knots) - 4
    coefficients = np.zeros(n)
    # B_0..B_3 depend on the first eight knots only: (value, x', x'') rows at the start
    first = BSpline(knots[:8], np.eye(4), 3)
    rows = np.vstack([first(knots[0], order)[:3] for order in range(3)])
    coefficients[:3] = np.linalg.solve(rows, np.asarray(start, dtype=float))
    coefficients[n - 3:] = end_x_m
    return coefficients


def _waypoints(plan, event_times_s, start_zmp_x_m, end_zmp_x_m):
    """
    Return (times, x) of the ZMP reference through the support.

    At each contact event the point the supports before and after share (the middle of a
    shared interval); the ZMP at the start and at the end is fixed by the hip's state there
    (at rest: the centre of mass, ahead of the hip by the bent knees). Inside each phase the
    path moves ``zmp.margin_m`` in from the support's ends within MARGIN_RAMP_S of the events,
    where the support is wide enough.
    """
    eps = 1e-6
    t = np.asarray(event_times_s)
    before, after = (support(contact_points(plan, tt, plan.positions(tt)))
                     for tt in (np.maximum(t - eps, 0.0), np.minimum(t + eps, plan.duration_s)))
    lo = np.maximum(before.rear_x_m, after.rear_x_m)
    hi = np.minimum(before.front_x_m, after.front_x_m)
    x = 0.5 * (lo + hi)
    x[0], x[-1] = start_zmp_x_m, end_zmp_x_m
    margin = plan.params.zmp.margin_m
    if margin <= 0.0 or len(t) < 2:
        return t, x
    ramp = np.minimum(MARGIN_RAMP_S, np.diff(t) / 3.0)
    inner_t = np.concatenate([t[:-1] + ramp, t[1:] - ramp])
    middle = 0.5 * (t[:-1] + t[1:])
    phase = support(contact_points(plan, middle, plan.positions(middle)))
    lo_p = np.tile(phase.rear_x_m + margin, 2)
    hi_p = np.tile(phase.front_x_m - margin, 2)
    inner_x = np.interp(inner_t, t, x)
    inside = np.where(lo_p <= hi_p, np.clip(inner_x, lo_p, np.maximum(lo_p, hi_p)),
                      0.5 * (lo_p + hi_p))
    order = np.argsort(np.concatenate([t, inner_t]), kind='stable')
    return np.concatenate([t, inner_t])[order], np.concatenate([x, inside])[order]


def _moving_mass(body):
    """
    Return the mass that moves with the hip and its centre (x, z) relative to the hip.

    The trunk, and each leg link by the share of a hip shift it follows with the ankle held
    (1 at the hip, 0 at the ankle, linear along the leg). Only the fit's speed of convergence
    depends on it: the rest of the legs' reaction is taken from the previous solution.
    """
    trunk, *leg = body.links
    length = body.thigh_m + body.shank_m
    mass, mx, mz = trunk.mass_kg, trunk.mass_kg * trunk.com_x_m, trunk.mass_kg * trunk.com_z_m
    for link, top in zip(leg, (0.0, body.thigh_m, length)):
        depth = top - link.com_z_m
        share = 2.0 * link.mass_kg * max(0.0, 1.0 - depth / length)
        mass, mz = mass + share, mz - share * depth
    return mass, mx / mass, mz / mass


def _legs_reaction(params, cartesian, hip_x, body, moving):
    """
    Return the legs' part of the ground reaction (force x, z, moment) not in ``moving``.

    ``cartesian`` is (position, velocity, acceleration) of the walk at the fit times;
    ``hip_x`` (position, velocity, acceleration arrays) replaces their hip x column (the feet
    and the hip z do not change). ``moving`` is the (mass, cx, cz) the fit moves with the
    hip. Returns None when a leg cannot reach a pose.
    """
    pos, vel, acc = (a.copy() for a in cartesian)
    for values, a in zip(hip_x, (pos, vel, acc)):
        a[:, 6] = values
    hip = ((pos[:, 6], pos[:, 7]), (acc[:, 6], acc[:, 7]))
    whole = multibody_wrench(body, hip, (pos[:, 8], 0.0, acc[:, 8]),
                             leg_states(params, pos, vel, acc))
    mass, cx, cz = moving
    own = body_wrench(mass, hip[0][0] + cx, hip[0][1] + cz, hip[1][0], hip[1][1])
    legs = (whole.force_x_n - own.force_x_n, whole.force_z_n - own.force_z_n,
            whole.moment_y_nm - own.moment_y_nm)
    return legs if all(np.isfinite(v).all() for v in legs) else None


def fit_hip_x(plan, hip_start, end_x_m, body, multibody):
    """
    Return the hip x (PPoly on [0, duration]) whose ZMP follows the support reference.

    Parameters
    ----------
    plan : WalkPlan
        The walk with its final feet and hip z; its hip x is the first guess of the legs.
    hip_start : tuple
        (x, x', x'') of the hip at t = 0.
    end_x_m : float
        Where the hip comes to rest (over the feet).
    body : BodyModel
        The rigid bodies (used when ``multibody``).
    multibody : bool
        Fit the exact ZMP of every body (else one mass at the hip).

    """
    duration = plan.duration_s
    # Midway between grid points: never on a contact event, where C1 walks jump.
    t = np.concatenate([[0.0], np.arange(0.5 * FIT_INTERVAL_S, duration, FIT_INTERVAL_S),
                        [duration]])
    knots = _knots(plan)
    build = _bases if len(t) <= BASIS_CACHE_MAX_SAMPLES else _bases.__wrapped__
    first, (b0, b1, b2, b3) = build(knots.tobytes(), t.tobytes())
    fixed = _end_coefficients(knots, hip_start, end_x_m)
    n = len(knots) - 4
    free = slice(3, n - 3)

    # The feet and the hip z are final; the hip x is replaced by each fit.
    position, velocity, acceleration = plan.sample_cartesian(t)
    ends = plan.sample(np.array([0.0, duration])).zmp_x_m
    sup = support(contact_points(plan, t, position))
    slope = sup.slope
    line_c = sup.rear_z_m - slope * sup.rear_x_m
    z, ddz = position[:, 7], acceleration[:, 7]
    g_z = ddz + GRAVITY_M_S2
    events = np.union1d(plan.swing_start_s[:, None] + np.array(
        plan.step_times.contact_changes_s), [0.0, duration])
    events = np.unique(np.round(events[(events >= 0.0) & (events <= duration)], 9))
    wt, wx = _waypoints(plan, events, float(ends[0]), float(ends[1]))
    ref = np.interp(t, wt, wx)

    mass, cx, cz = _moving_mass(body) if multibody else (1.0, 0.0, 0.0)
    height = z + cz - line_c - ref * slope
    # Near a contact change the ZMP has no room (the supports share a point): weigh it more.
    near = np.abs(t[:, None] - events[None, :]).min(axis=1) if len(t) * len(events) < 4e6 \
        else np.abs(t - events[np.clip(np.searchsorted(events, t), 0, len(events) - 1)])
    weight = np.where(near < EVENT_WINDOW_S, EVENT_WEIGHT, 1.0)
    # Least squares |a c - b|^2 + JERK_WEIGHT |jerk c|^2 over the free coefficients: the
    # normal equations are banded (bandwidth 3) and positive definite (Cholesky).
    a = weight[:, None] * (b0 - (height / g_z)[:, None] * b2)
    normal = (_normal_band(a, first, n) + JERK_WEIGHT * _normal_band(b3, first, n))[:, free]
    for d in range(1, 4):
        normal[3 - d, :d] = 0.0  # above the free block
    try:
        factor = cholesky_banded(normal)
    except np.linalg.LinAlgError:
        raise PlanningError('the ZMP hip fit has no solution (hip.mode zmp)') from None
    offset = _times(a, first, fixed)
    jerk_offset = JERK_WEIGHT * _transposed_times(b3, first, _times(b3, first, fixed), n)
    legs = (0.0, 0.0, 0.0)
    coefficients = fixed
    for iteration in range(ITERATIONS if multibody else 1):
        if iteration:
            hip = tuple(_times(rows, first, coefficients) for rows in (b0, b1, b2))
            legs = _legs_reaction(plan.params, (position, velocity, acceleration), hip, body,
                                  (mass, cx, cz))
            if legs is None:
                break  # a leg cannot reach: the planner's reach check names it
        legs_fx, legs_fz, legs_m = legs
        b = weight * (ref + (legs_m - (line_c + ref * slope) * legs_fx + ref * legs_fz)
                      / (mass * g_z) - cx)
        rhs = _transposed_times(a, first, b - offset, n) - jerk_offset
        coefficients = fixed.copy()
        coefficients[free] = cho_solve_banded((factor, False), rhs[free])
        if not np.isfinite(coefficients).all():
            raise PlanningError('the ZMP hip fit has no solution (hip.mode zmp)')
    hip_x = PPoly.from_spline(BSpline(knots, coefficients, 3, extrapolate=False))
    keep = np.diff(hip_x.x) > 0.0
    hip_x = PPoly.construct_fast(hip_x.c[:, keep], np.append(hip_x.x[:-1][keep], duration),
                                 extrapolate=False)
    return hip_x
