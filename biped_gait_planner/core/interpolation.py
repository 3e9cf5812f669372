"""
The paper's three interpolation methods, built on scipy.interpolate.

Every function returns a :class:`scipy.interpolate.PPoly` of degree 3 whose domain is exactly the
knot interval; the walk assembles these pieces with :func:`concatenate`.
"""

import functools

import numpy as np
from scipy.interpolate import CubicHermiteSpline, CubicSpline, make_interp_spline, PPoly

from .errors import ParameterError, PlanningError

#: End conditions of method 3 as (derivative order, value) pairs, SPEC 4.
BOUNDARY_CONDITIONS = {
    'rest': [(1, 0.0), (2, 0.0)],
    'clamped': [(1, 0.0)],
    'natural': [(2, 0.0)],
}


def _strip(pp: PPoly) -> PPoly:
    """Drop the zero-length intervals that PPoly.from_spline keeps at repeated knots."""
    keep = np.nonzero(np.diff(pp.x) > 0.0)[0]
    x = np.append(pp.x[keep], pp.x[keep[-1] + 1])
    return PPoly.construct_fast(pp.c[:, keep], x, extrapolate=False)


def _virtual_knots(t, n_left, n_right):
    """
    Knot vector for a cubic B-spline with extra end conditions (SPEC 3 erratum 4).

    Each end with two conditions needs one virtual knot; it is placed in that end's first
    (last) interval, so a single interval gets them at its thirds.
    """
    t = np.asarray(t, dtype=float)
    extra = [[] for _ in range(len(t) - 1)]
    for _ in range(n_left - 1):
        extra[0].append('left')
    for _ in range(n_right - 1):
        extra[-1].append('right')
    interior = list(t[1:-1])
    for i, marks in enumerate(extra):
        if marks:
            fractions = np.arange(1, len(marks) + 1) / (len(marks) + 1)
            interior.extend(t[i] + fractions * (t[i + 1] - t[i]))
    return np.concatenate([[t[0]] * 4, np.sort(interior), [t[-1]] * 4])


def c2_spline(t, y, start, end) -> PPoly:
    """
    Return the C2 cubic spline through ``(t, y)`` with derivative conditions at both ends.

    Parameters
    ----------
    t, y : array_like
        Strictly increasing knot times (at least two) and values.
    start, end : list of (int, float)
        ``(order, value)`` conditions at ``t[0]`` and ``t[-1]``, order 1 or 2, one or two each.

    """
    t = np.asarray(t, dtype=float)
    knots = _virtual_knots(t, len(start), len(end))
    try:
        spline = make_interp_spline(t, np.asarray(y, dtype=float), k=3, t=knots,
                                    bc_type=(list(start), list(end)))
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise PlanningError(f'cannot interpolate through the knot times {t.tolist()} s ({exc}); '
                            'the timing.* intervals are too short or too uneven') from None
    return _strip(PPoly.from_spline(spline))


def hermite(t, y, v) -> PPoly:
    """Return the piecewise cubic Hermite interpolant with velocities ``v`` (methods 1-2)."""
    spline = CubicHermiteSpline(np.asarray(t, float), np.asarray(y, float), np.asarray(v, float))
    return PPoly.construct_fast(spline.c, spline.x, extrapolate=False)


def heuristic_velocities(t, y, v_start=0.0, v_end=0.0):
    """
    Return via velocities by Eq. (9)-(10).

    Zero where the slopes of the neighbouring segments differ in sign, else their mean; the
    end velocities are ``v_start`` and ``v_end``.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    slopes = np.diff(y) / np.diff(t)
    left, right = slopes[:-1], slopes[1:]
    inner = np.where(np.sign(left) == np.sign(right), 0.5 * (left + right), 0.0)
    return np.concatenate([[v_start], inner, [v_end]])


def interpolate(t, y, method, boundary='rest', via_velocities=None) -> PPoly:
    """
    Interpolate one channel through its knots with the paper's method 1, 2 or 3.

    Parameters
    ----------
    t, y : array_like
        Knot times and values.
    method : int
        1: Hermite with ``via_velocities`` at the inner knots (end velocities 0);
        2: Hermite with Eq. (9)-(10) velocities; 3: C2 spline with ``boundary``.
    boundary : str
        ``rest``, ``clamped`` or ``natural`` (method 3 only).
    via_velocities : array_like, optional
        Method 1: one velocity per inner knot.

    """
    if method == 1:
        via = np.asarray(via_velocities, dtype=float)
        if via.shape != (len(t) - 2,):
            raise ParameterError('walk.via_velocities', list(via), f'needs {len(t) - 2} '
                                 'values for this channel')
        return hermite(t, y, np.concatenate([[0.0], via, [0.0]]))
    if method == 2:
        return hermite(t, y, heuristic_velocities(t, y))
    if method == 3:
        conditions = BOUNDARY_CONDITIONS[boundary]
        return c2_spline(t, y, conditions, conditions)
    raise ParameterError('walk.method', method, 'must be one of 1, 2, 3')


def periodic_spline(t, y) -> PPoly:
    """Return the C2 periodic cubic spline through ``(t, y)`` (``y[0] == y[-1]``)."""
    spline = CubicSpline(np.asarray(t, float), np.asarray(y, float), bc_type='periodic')
    return PPoly(spline.c, spline.x, extrapolate='periodic')


def join(t0, state0, t1, state1, method) -> PPoly:
    """
    Return a cubic piece from state ``(p, v, a)`` at ``t0`` to ``state1`` at ``t1``.

    Method 3 matches position, velocity and acceleration (C2, two virtual knots); methods 1-2
    match position and velocity (one cubic Hermite segment, C1).
    """
    if method == 3:
        # The C2 join is linear in the six end values: combine the joins of unit end values
        # (built once per duration by :func:`c2_spline`) instead of solving again.
        basis, x = _c2_join_basis(float(t1) - float(t0))
        values = np.array([state0[0], state0[1], state0[2], state1[0], state1[1], state1[2]],
                          dtype=float)
        return PPoly.construct_fast(np.tensordot(values, basis, axes=1), x + t0,
                                    extrapolate=False)
    return hermite([t0, t1], [state0[0], state1[0]], [state0[1], state1[1]])


@functools.lru_cache(maxsize=256)
def _c2_join_basis(duration_s: float):
    """Return the coefficients (6, 4, n) of the C2 joins of unit end values, and breakpoints."""
    pieces = []
    for i in range(6):
        e = np.zeros(6)
        e[i] = 1.0
        pieces.append(c2_spline([0.0, duration_s], [e[0], e[3]], [(1, e[1]), (2, e[2])],
                                [(1, e[4]), (2, e[5])]))
    basis = np.stack([pp.c for pp in pieces])
    basis.flags.writeable = False
    x = pieces[0].x.copy()
    x.flags.writeable = False
    return basis, x


def constant(t0, t1, value) -> PPoly:
    """Return the constant ``value`` on ``[t0, t1]`` as a cubic PPoly."""
    c = np.zeros((4, 1))
    c[3, 0] = value
    return PPoly.construct_fast(c, np.array([t0, t1], dtype=float), extrapolate=False)


def shifted(pp: PPoly, dt: float, dy: float = 0.0, t0=None, t1=None) -> PPoly:
    """
    Return ``pp(t - dt) + dy``, restricted to ``[t0, t1]`` if given.

    A periodic ``pp`` is unrolled over as many periods as ``[t0, t1]`` (required) needs.
    """
    x0 = pp.x  # one read of each property: scipy converts the array on every read
    x = x0 + dt
    c = pp.c.copy()
    if pp.extrapolate == 'periodic':
        period = x0[-1] - x0[0]
        first = int(np.floor((t0 - x[0]) / period + 1e-12))
        last = int(np.ceil((t1 - x[0]) / period - 1e-12))
        reps = max(last - first, 1)
        x = np.concatenate([x[:-1] + (first + i) * period for i in range(reps)]
                           + [[x[-1] + (last - 1) * period]])
        c = np.tile(c, (1, reps))
    c[-1] += dy
    moved = PPoly.construct_fast(c, x, extrapolate=False)
    return moved if t0 is None else restrict(moved, t0, t1)


def restrict(pp: PPoly, t0: float, t1: float) -> PPoly:
    """Return ``pp`` on ``[t0, t1]`` only, re-expanding the first interval at ``t0``."""
    px = pp.x
    inner = px[(px > t0) & (px < t1)]
    x = np.concatenate([[t0], inner, [t1]])
    return PPoly.construct_fast(_reexpand(pp, x[:-1]), x, extrapolate=False)


def _reexpand(pp: PPoly, bases: np.ndarray) -> np.ndarray:
    """Coefficients of ``pp`` on intervals starting at ``bases`` (Taylor series at each base)."""
    idx, h = _bases_in(pp.x, bases)
    return _taylor(pp.c[:, idx], h.reshape(h.shape + (1,) * (pp.c.ndim - 2)))


def _bases_in(px: np.ndarray, bases: np.ndarray) -> tuple:
    """Return the interval of breakpoints ``px`` holding each base, and the offset in it."""
    idx = np.clip(np.searchsorted(px, bases, side='right') - 1, 0, len(px) - 2)
    return idx, bases - px[idx]


def _taylor(c: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Return cubic coefficients ``c`` (4, ...) moved by ``h`` along their variable."""
    return np.array([
        c[0],
        3 * c[0] * h + c[1],
        (3 * c[0] * h + 2 * c[1]) * h + c[2],
        ((c[0] * h + c[1]) * h + c[2]) * h + c[3],
    ])


def concatenate(pieces) -> PPoly:
    """Join contiguous PPoly pieces (each on its own domain) into one PPoly."""
    xs, cs = [], []
    for piece in pieces:
        xs.append(piece.x[1:])
        cs.append(piece.c)
    xs[0] = pieces[0].x
    return PPoly.construct_fast(np.concatenate(cs, axis=1), np.concatenate(xs), extrapolate=False)


def merge(channels) -> PPoly:
    """
    Put several scalar PPolys on their common breakpoints: one PPoly with one column each.

    Every channel must cover the same domain; the result evaluates all channels in one call.
    """
    x = np.unique(np.concatenate([pp.x for pp in channels]))
    c = np.empty((4, len(x) - 1, len(channels)))
    h = np.empty((len(x) - 1, len(channels)))
    for k, pp in enumerate(channels):   # gathered, then moved in one pass
        idx, h[:, k] = _bases_in(pp.x, x[:-1])
        c[:, :, k] = pp.c[:, idx]
    return PPoly.construct_fast(_taylor(c, h), x, extrapolate=False)


def knot_jumps(pp: PPoly, orders=(0, 1, 2)) -> np.ndarray:
    """
    Return |right - left| limits of each derivative order at every inner breakpoint.

    Computed from the coefficients, so a C2 curve gives round-off, not a finite difference.
    Shape (len(orders), number of inner breakpoints[, columns]).
    """
    h = np.diff(pp.x)[:-1].reshape((-1,) + (1,) * (pp.c.ndim - 2))
    left = pp.c[:, :-1]
    right = pp.c[:, 1:]
    out = []
    for n in orders:
        d_left = sum(left[i] * _falling(3 - i, n) * h ** (3 - i - n) for i in range(4 - n))
        d_right = right[3 - n] * _falling(n, n)
        out.append(np.abs(d_right - d_left))
    return np.array(out)


def _falling(k, n):
    """Return k (k - 1) ... (k - n + 1)."""
    result = 1.0
    for i in range(n):
        result *= k - i
    return result
