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

A 3D walk (``walk.lateral``, issue 15) fits its hip y by the same least squares, at the same
times and with the same design matrix: the lateral ZMP on the support plane is linear in the
hip y as the ZMP x is in the hip x, and its reference passes the lateral supports' shared
points (:func:`~.lateral.lateral_support`, ``zmp.margin_y_m`` inside their side edges). Both
fits take the legs' 3D reaction (:func:`~.lateral.legs_reaction_3d`) from the fit before.
"""

from dataclasses import dataclass
import functools
from typing import Any, Sequence, Tuple

import numpy as np
from scipy import sparse
from scipy.interpolate import BSpline, PPoly
from scipy.linalg import cho_solve_banded, cholesky_banded
from scipy.optimize import lsq_linear

from .dynamics import body_wrench, GRAVITY_M_S2, multibody_wrench
from .errors import PlanningError
from .lateral import legs_reaction_3d, reference_extents
from .stability import contact_points, foot_rolls, support
from .walk import leg_states

#: Spacing of the hip spline's knots; in double support with a contact overlap, closer.
KNOT_INTERVAL_S = 0.025
DOUBLE_SUPPORT_KNOT_INTERVAL_S = 0.01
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
#: With a contact overlap, the ZMP reference's event values move freely in bands at least
#: this wide (m), and are pulled this much towards their middles (1 / s, against the bends).
SMOOTH_MIN_BAND_M = 1e-6
SMOOTH_PULL = 30.0
#: Up to this many free event values the bands' least squares is solved dense and exactly.
SMOOTH_DENSE_MAX_FREE = 150
#: A double support whose contacts are this far apart in x (m) or more has a spine.
SPINE_MIN_GAP_M = 0.01


@dataclass(frozen=True)
class Shape:
    """
    How the ZMP reference and the fit use the room of the contact schedule.

    Attributes
    ----------
    smooth : bool
        The reference's event values are the smoothest path within the bands
        (:func:`_smoothest`), not the middles of the shared stretches.
    spine : bool
        The lateral reference lies on the double supports' spine at their events
        (:func:`_spine_pins`).
    double_support_knot_interval_s : float
        Spacing of the hip's knots in double support (elsewhere KNOT_INTERVAL_S).
    double_support_weight : float
        Weight of the fit samples in double support, where the support is narrowest (near a
        contact event the samples weigh EVENT_WEIGHT anyway).
    lead_margin : bool
        A 3D walk's lead-in ends with the ZMP ``zmp.margin_m`` behind the first swing foot's
        toe, not on it.
    iterations : int
        Fits of the multibody ZMP (each later one takes the legs' reaction from the one
        before): with room three leave the exact ZMP within 1 mm of four's margin.

    """

    smooth: bool
    spine: bool
    double_support_knot_interval_s: float
    double_support_weight: float
    lead_margin: bool
    iterations: int

    @classmethod
    def of(cls, plan) -> 'Shape':
        """
        Return ROOM for a schedule with a contact overlap, else PAPER.

        With ``timing.contact_overlap_s`` 0 (the paper's schedule) the supports share a
        single point at every contact change: there is no room to use, and the walk is the
        first releases', bit for bit.
        """
        return ROOM if plan.step_times.heel_off_s > 0.0 else PAPER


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


#: The first releases' reference (the paper's schedule, no room).
PAPER = Shape(smooth=False, spine=False, double_support_knot_interval_s=KNOT_INTERVAL_S,
              double_support_weight=1.0, lead_margin=False, iterations=ITERATIONS)
#: The reference of a schedule with a contact overlap.
ROOM = Shape(smooth=True, spine=True,
             double_support_knot_interval_s=DOUBLE_SUPPORT_KNOT_INTERVAL_S,
             double_support_weight=EVENT_WEIGHT, lead_margin=True, iterations=ITERATIONS - 1)


def _both_down(plan, t_s, position):
    """Return whether both feet touch the ground at ``t_s`` (double support)."""
    points = contact_points(plan, t_s, position)
    return ~np.isnan(points[0][0]) & ~np.isnan(points[1][0])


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
    middle = 0.5 * (ends[:-1] + ends[1:])
    spacing = np.where(_both_down(plan, middle, plan.positions(middle)),
                       Shape.of(plan).double_support_knot_interval_s, KNOT_INTERVAL_S)
    pieces = np.maximum(1, np.ceil(np.diff(ends) / spacing - 1e-9).astype(int))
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


def _x_extent(plan, t_s):
    """Return the support's (rear, front) x at ``t_s``."""
    pos = plan.positions(t_s)
    points = contact_points(plan, t_s, pos)
    if plan.lateral is not None:
        return reference_extents(plan, points, pos)[:2]
    sup = support(points)
    return sup.rear_x_m, sup.front_x_m


def _y_extent(plan, t_s):
    """Return the lateral support's (lo, hi) y at ``t_s`` (a 3D walk)."""
    pos = plan.positions(t_s)
    return reference_extents(plan, contact_points(plan, t_s, pos), pos)[2:]


def _waypoints(plan, event_times_s, start_zmp_x_m, end_zmp_x_m, extent=_x_extent,
               margin=None, pinned=()):
    """
    Return (times, x) of the ZMP reference through the support.

    ``extent`` gives the support's (low, high) ends at given times: in x (default) or, for
    the lateral reference, in y; ``margin`` is ``zmp.margin_m`` unless given; ``pinned``
    (time, value) pairs fix the reference at those events.

    At each contact event the point the supports before and after share (the middle of a
    shared interval); the ZMP at the start and at the end is fixed by the hip's state there
    (at rest: the centre of mass, ahead of the hip by the bent knees). Inside each phase the
    path moves ``zmp.margin_m`` in from the support's ends within MARGIN_RAMP_S of the events,
    where the support is wide enough.
    """
    eps = 1e-6
    t = np.asarray(event_times_s)
    before, after = (extent(plan, tt)
                     for tt in (np.maximum(t - eps, 0.0), np.minimum(t + eps, plan.duration_s)))
    lo = np.maximum(before[0], after[0])
    hi = np.minimum(before[1], after[1])
    x = 0.5 * (lo + hi)
    fixed = np.zeros(len(t), dtype=bool)
    fixed[[0, -1]] = True
    x[0], x[-1] = start_zmp_x_m, end_zmp_x_m
    for t_pin, value in pinned:
        i = np.argmin(np.abs(t - t_pin))
        x[i], fixed[i] = value, True
    margin = plan.params.zmp.margin_m if margin is None else margin
    if Shape.of(plan).smooth:
        x = _smoothest(t, x, fixed, lo + margin, hi - margin)
    if margin <= 0.0 or len(t) < 2:
        return t, x
    ramp = np.minimum(MARGIN_RAMP_S, np.diff(t) / 3.0)
    inner_t = np.concatenate([t[:-1] + ramp, t[1:] - ramp])
    middle = 0.5 * (t[:-1] + t[1:])
    phase = extent(plan, middle)
    lo_p = np.tile(phase[0] + margin, 2)
    hi_p = np.tile(phase[1] - margin, 2)
    inner_x = np.interp(inner_t, t, x)
    inside = np.where(lo_p <= hi_p, np.clip(inner_x, lo_p, np.maximum(lo_p, hi_p)),
                      0.5 * (lo_p + hi_p))
    order = np.argsort(np.concatenate([t, inner_t]), kind='stable')
    return np.concatenate([t, inner_t])[order], np.concatenate([x, inside])[order]


def _smoothest(t, x, fixed, lo, hi):
    """
    Return the event values of the piecewise-linear path that bends least within the bands.

    Each free value lies in its band ``[lo, hi]`` (the supports before and after its event,
    shrunk by the margin; a band narrower than that keeps ``x``, the middle of the shared
    stretch); the sum of the squared changes of slope between events is least (scipy's
    bounded linear least squares), so the ZMP advances as evenly as the supports allow
    instead of jumping to each shared stretch's middle.
    """
    free = ~fixed & np.isfinite(lo) & np.isfinite(hi) & (hi - lo > SMOOTH_MIN_BAND_M)
    if len(t) < 3 or not free.any() or not np.isfinite(x[~free]).all():
        return x   # the middles (a support without ends: the planner's checks decide)
    dt = np.maximum(np.diff(t), 1e-9)
    rows = np.arange(len(t) - 2)
    bend = sparse.coo_matrix((np.concatenate([1.0 / dt[:-1], -1.0 / dt[:-1] - 1.0 / dt[1:],
                                              1.0 / dt[1:]]),
                              (np.tile(rows, 3), np.concatenate([rows, rows + 1, rows + 2]))),
                             shape=(len(t) - 2, len(t))).tocsc()
    # A small pull towards the middle of each band makes the least bend unique.
    pull = sparse.diags(np.full(len(t), float(SMOOTH_PULL)), format='csc')
    a = sparse.vstack([bend, pull]).tocsc()
    b = -(a[:, ~free] @ x[~free]) + np.concatenate([np.zeros(len(t) - 2),
                                                    SMOOTH_PULL * 0.5 * (lo + hi)])
    b[len(t) - 2:][~free] = 0.0
    inside = np.clip(x[free], lo[free], hi[free])
    # The dense exact solver (bvls: 1 ms at 30 free values, seconds at 400) for short walks,
    # the sparse trust-region one (20-30 ms at any size) for long ones.
    if free.sum() <= SMOOTH_DENSE_MAX_FREE:
        solved = lsq_linear(a[:, free].toarray(), b, bounds=(lo[free], hi[free]),
                            method='bvls').x
    else:
        solved = lsq_linear(a[:, free], b, bounds=(lo[free], hi[free]), lsq_solver='lsmr').x
    out = x.copy()
    out[free] = np.clip(np.where(np.isfinite(solved), solved, inside), lo[free], hi[free])
    return out


def _spine_pins(plan, events, zmp_x):
    """
    Return (time, y) pins of the lateral ZMP reference at the double supports' events.

    Between a rear contact (its front end at ``a``) and a front contact (its rear end at
    ``b > a``) the support polygon is widest along its spine: the rear foot's centre line
    until ``a``, then the straight line to the front foot's centre line at ``b``. At each
    event of a double support (both feet touch just before or just after it) the lateral
    reference is put on the spine at the event's ZMP x, so the x and y references, both
    linear between events, move along it instead of crossing the polygon's slanted sides.
    """
    eps = 1e-6
    out = []
    for side in (-eps, eps):
        tt = np.clip(events + side, 0.0, plan.duration_s)
        pos = plan.positions(tt)
        points = contact_points(plan, tt, pos)
        y = [pos[:, plan.channels.index(f'{foot}_ankle_y')] for foot in ('left', 'right')]
        down = [~np.isnan(points[f][0]) for f in range(2)]
        rear = np.where(points[0][0] <= points[1][0], 0, 1)
        a = np.where(rear == 0, points[0][2], points[1][2])       # the rear contact's front
        b = np.where(rear == 0, points[1][0], points[0][0])       # the front contact's rear
        y_rear, y_front = np.where(rear == 0, y[0], y[1]), np.where(rear == 0, y[1], y[0])
        with np.errstate(invalid='ignore', divide='ignore'):
            share = np.clip((zmp_x - a) / (b - a), 0.0, 1.0)
        spine = y_rear + share * (y_front - y_rear)
        out.append((down[0] & down[1] & (b - a > SPINE_MIN_GAP_M), spine))
    (before, y_before), (after, y_after) = out
    inner = (events > 0.0) & (events < plan.duration_s)
    return [(float(t), float(ya if a else yb)) for t, a, b, ya, yb in
            zip(events, after, before, y_after, y_before) if (a or b) and t in events[inner]]


def _lead_pin(plan):
    """
    Return the ZMP x pinned at the end of a 3D walk's lead-in: the first swing foot's toe.

    After the lead-in the first swing starts as in a running walk, with the ZMP on the foot
    that rolls over its toe (its toe edge is all of that foot's support) from its heel-off
    (``timing.contact_overlap_s`` after the lead-in). None pinned else.
    """
    lead = plan.lead_s
    if lead <= 0.0 or not foot_rolls(plan, 0)[0]:   # (a flat foot: its whole sole supports)
        return []
    lead += plan.step_times.heel_off_s
    t = np.array([lead + 1e-6])
    toe = float(contact_points(plan, t, plan.positions(t))[plan.swing_feet[0]][0][0])
    # With an overlap the stance foot is flat beside it: the reference keeps the margin.
    return [(lead, toe - plan.params.zmp.margin_m * Shape.of(plan).lead_margin)]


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

    The sagittal walk's fit: :func:`fit_hip` without the lateral one.
    """
    return fit_hip(plan, hip_start, end_x_m, body, multibody)[0]


def _spline(knots, coefficients, duration):
    """Return the cubic B-spline of ``coefficients`` as a PPoly without empty pieces."""
    pp = PPoly.from_spline(BSpline(knots, coefficients, 3, extrapolate=False))
    keep = np.diff(pp.x) > 0.0
    return PPoly.construct_fast(pp.c[:, keep], np.append(pp.x[:-1][keep], duration),
                                extrapolate=False)


def fit_hip(plan: Any, hip_start: Sequence[float], end_x_m: float, body: Any, multibody: bool,
            lateral: Tuple[Sequence[float], float] | None = None) -> Tuple[PPoly, ...]:
    """
    Return the hip x and, for a 3D walk, y (PPolys) whose ZMP follows the support reference.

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
    lateral : tuple, optional
        A 3D walk's ((y, y', y'') of the hip at t = 0, the hip y at rest at the end): fit the
        hip y too, with the 3D bodies (``plan`` is a 3D walk, its hip y the first guess).

    Returns
    -------
    list of PPoly
        [hip x] or [hip x, hip y].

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
    ends = plan.sample(np.array([0.0, duration]), efforts=False).zmp_x_m
    sup = support(contact_points(plan, t, position))
    slope = sup.slope
    line_c = sup.rear_z_m - slope * sup.rear_x_m
    z, ddz = position[:, 7], acceleration[:, 7]
    g_z = ddz + GRAVITY_M_S2
    events = np.union1d(plan.swing_start_s[:, None] + np.array(
        plan.step_times.contact_changes_s), [0.0, duration] + plan.inherited_flat_s())
    events = np.unique(np.round(events[(events >= 0.0) & (events <= duration)], 9))
    wt, wx = _waypoints(plan, events, float(ends[0]), float(ends[1]), pinned=_lead_pin(plan))
    ref = np.interp(t, wt, wx)

    mass, cx, cz = _moving_mass(body) if multibody else (1.0, 0.0, 0.0)
    height = z + cz - line_c - ref * slope
    # Near a contact change the ZMP has no room (the supports share a point): weigh it more.
    near = np.abs(t[:, None] - events[None, :]).min(axis=1) if len(t) * len(events) < 4e6 \
        else np.abs(t - events[np.clip(np.searchsorted(events, t), 0, len(events) - 1)])
    weight = np.where(near < EVENT_WINDOW_S, EVENT_WEIGHT, 1.0)
    # In double support the support is narrowest: no less than near an event (with room).
    weight = np.where(_both_down(plan, t, position),
                      np.maximum(weight, Shape.of(plan).double_support_weight), weight)
    # Least squares |a c - b|^2 + JERK_WEIGHT |jerk c|^2 over the free coefficients: the
    # normal equations are banded (bandwidth 3) and positive definite (Cholesky).
    a = weight[:, None] * (b0 - (height / g_z)[:, None] * b2)
    normal = (_normal_band(a, first, n) + JERK_WEIGHT * _normal_band(b3, first, n))[:, free]
    for d in range(1, 4):
        normal[3 - d, :d] = 0.0  # above the free block
    try:
        factor = cholesky_banded(normal)
    except (np.linalg.LinAlgError, ValueError):   # ValueError: a NaN in the walk's samples
        raise PlanningError('the ZMP hip fit has no solution (hip.mode zmp)',
                            name='hip.mode') from None

    def solve(fixed_c, b):
        rhs = _transposed_times(a, first, b - _times(a, first, fixed_c), n) - JERK_WEIGHT * \
            _transposed_times(b3, first, _times(b3, first, fixed_c), n)
        out = fixed_c.copy()
        out[free] = cho_solve_banded((factor, False), rhs[free])
        if not np.isfinite(out).all():
            raise PlanningError('the ZMP hip fit has no solution (hip.mode zmp)', name='hip.mode')
        return out

    if lateral is not None:
        fixed_y = _end_coefficients(knots, lateral[0], lateral[1])
        zmp_y = plan.sample(np.array([0.0, duration]), efforts=False).zmp_y_m
        # After a lead-in the first swing starts as in a running walk: the ZMP on its foot.
        lead = plan.lead_s
        pinned = [(lead + plan.step_times.heel_off_s,
                   plan.footholds[0].y_m)] if lead > 0.0 else []
        if Shape.of(plan).spine:
            pinned += _spine_pins(plan, events, np.interp(events, wt, wx))
        ref_y = np.interp(t, *_waypoints(plan, events, float(zmp_y[0]), float(zmp_y[1]),
                                         _y_extent, plan.params.zmp.margin_y_m, pinned))
        plane = line_c + ref * slope
        legs_y = (0.0, 0.0, 0.0)
        coefficients_y = fixed_y
    # The moving mass's centre, cx ahead of the hip: along the pelvis heading (3D).
    yaw = position[:, plan.channels.index('hip_yaw')] if lateral is not None else 0.0
    com_x, com_y = cx * np.cos(yaw), cx * np.sin(yaw)
    legs: Any = (0.0, 0.0, 0.0)
    coefficients = fixed
    for iteration in range(Shape.of(plan).iterations if multibody else 1):
        if iteration:
            hip = tuple(_times(rows, first, coefficients) for rows in (b0, b1, b2))
            if lateral is None:
                legs = _legs_reaction(plan.params, (position, velocity, acceleration), hip,
                                      body, (mass, cx, cz))
            else:
                hip_y = tuple(_times(rows, first, coefficients_y) for rows in (b0, b1, b2))
                legs = legs_reaction_3d(plan, (position, velocity, acceleration), (hip, hip_y),
                                        (mass, cx, cz))
                if legs is not None:  # (F_x, F_y, F_z, M_x, M_y)
                    legs, legs_y = (legs[0], legs[2], legs[4]), (legs[1], legs[2], legs[3])
            if legs is None:
                break  # a leg cannot reach: the planner's reach check names it
        legs_fx, legs_fz, legs_m = legs
        b = weight * (ref + (legs_m - (line_c + ref * slope) * legs_fx + ref * legs_fz)
                      / (mass * g_z) - com_x)
        coefficients = solve(fixed, b)
        if lateral is not None:
            legs_fy, legs_fz, legs_mx = legs_y
            coefficients_y = solve(fixed_y, weight * (
                ref_y + (ref_y * legs_fz - legs_mx - plane * legs_fy) / (mass * g_z) - com_y))
    out = (_spline(knots, coefficients, duration),)
    return out if lateral is None else out + (_spline(knots, coefficients_y, duration),)
