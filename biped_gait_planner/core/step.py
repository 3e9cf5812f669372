"""
One walking step (SPEC 3): the swing foot's knots and trajectory, and the periodic hip.

Times here are relative to the start of the swing: double support [0, T_d], single support
[T_d, T_c]; the swing foot's window is [0, T_c + T_d], in which it moves from heel-off to foot
flat (:class:`~.phases.StepTimes`: the whole window without ``timing.contact_overlap_s``).
"""

from dataclasses import dataclass
import functools
from typing import Tuple

import numpy as np
from scipy.interpolate import PPoly

from . import interpolation as ip
from .errors import PlanningError
from .foot import FootGeometry, Pivot, rotate
from .footsteps import StepRules
from .params import GaitParams
from .phases import StepTimes

#: A quantity's (position, velocity, acceleration).
Jet3 = Tuple[float, float, float]

#: An in-air knot closer than this (s) before the landing knot drops the landing knot.
MIN_VIA_GAP_S = 0.02


def foot_geometry(params: GaitParams) -> FootGeometry:
    """Return the foot geometry of ``params``."""
    f = params.foot
    return FootGeometry(f.ankle_height_m, f.heel_length_m, f.toe_length_m)


@dataclass(frozen=True)
class Foothold:
    """
    Where a foot rests: the sole point under the ankle at (x, height) on ground of slope.

    ``y_m`` is the foot's centre line in a 3D walk (None: the sagittal walk's, or a takeover
    state written before side steps, whose feet stood at +-hip_width / 2); ``yaw_rad`` its
    heading (None: 0, facing +x).
    """

    x_m: float
    height_m: float
    slope_rad: float
    y_m: float | None = None
    yaw_rad: float | None = None


def in_plane(foothold: Foothold | None) -> bool:
    """
    Return whether ``foothold`` is a pose of a walk in the plane: it has a heading.

    Such a foot touches flat (it turns, or steps along its heading, which the pivots along x
    do not follow); a foothold of a walk along x has none (``yaw_rad`` None).
    """
    return foothold is not None and foothold.yaw_rad is not None


def rolls(start: Foothold, end: Foothold,
          after: Foothold | None = None) -> Tuple[bool, bool]:
    """
    Return whether a swing rolls its foot over the toe as it leaves and over the heel as it lands.

    Facing +x, a step ahead or in place does both (in place by no angle: the contact model
    keeps the toe and heel edges); a step back neither: it lifts and lands its foot flat. A
    foot with a heading (:func:`in_plane`: turned, or a stride of a velocity walk) touches
    flat; so does a foot landing where the next swing (landing on ``after``) has one, so
    that a turn's first double support has this foot's whole sole.
    """
    ahead = end.x_m - start.x_m >= 0.0 and not in_plane(start) and not in_plane(end)
    return ahead, ahead and not in_plane(after)


@dataclass(frozen=True)
class SwingKnots:
    """Breakpoints of one swing (Eq. 1-3 with SPEC 3 errata), relative to the swing start."""

    times_s: tuple          # heel-off, T_d, T_m, T_c, foot flat (StepTimes.knots_s)
    x_m: tuple              # ankle x at the five times
    z_m: tuple              # ankle z at the five times
    pitch_rad: tuple        # foot pitch at heel-off, T_d, T_c, foot flat
    toe_pivot: Pivot        # rotation about the toe during [heel-off, T_d]
    heel_pivot: Pivot       # rotation about the heel during [T_c, foot flat]
    via: tuple = ()         # extra in-air knots (t, x, z), e.g. above an obstacle's corners
    end_s: float | None = None  # the end of the swing's window, T_c + T_d (None: times_s[-1])

    @property
    def window_end_s(self) -> float:
        """Return the end of the swing's window: the foot rests flat from times_s[-1] on."""
        return self.times_s[-1] if self.end_s is None else self.end_s

    @property
    def pitch_times_s(self):
        """Return the times of the pitch knots."""
        t = self.times_s
        return (t[0], t[1], t[3], t[4])


def foot_angles(params: GaitParams, swing_m: float) -> Tuple[float, float]:
    """
    Return the toe-off and heel-strike angles (rad) of a swing ``swing_m`` long.

    ``foot.toe_off_angle_rad`` and ``foot.heel_strike_angle_rad``; a swing shorter than the
    shortest they allow (:class:`~.footsteps.StepRules`) rolls its foot over the toe and the
    heel by those angles scaled down with its length (a short step needs no toe roll).
    """
    f = params.foot
    shortest = StepRules.of(params).shortest_swing_m
    scale = 1.0 if swing_m >= shortest else max(swing_m, 0.0) / shortest
    return f.toe_off_angle_rad * scale, f.heel_strike_angle_rad * scale


def _landing_knot(params: GaitParams, strike_s: float, ankle_strike) -> tuple | None:
    """
    Return the landing knot (t, x, z) of a swing, or None (``swing.landing_height_m`` 0).

    ``swing.landing_height_m`` right above the heel-strike ankle, ``swing.landing_time_s``
    before heel strike (``strike_s``): the heel comes down onto the ground rather than along
    it, so a leg that sags a few millimetres under its load lands a few milliseconds early
    instead of skimming the floor for a tenth of a second.
    """
    s = params.swing
    if s.landing_height_m <= 0.0:
        return None
    return (strike_s - s.landing_time_s, float(ankle_strike[0]),
            float(ankle_strike[1]) + s.landing_height_m)


def swing_knots(params: GaitParams, start: Foothold, end: Foothold, apex_x_m: float,
                apex_z_m: float, step: int = 1, via=(),
                after: Foothold | None = None) -> SwingKnots:
    """
    Return the knots of a swing from ``start`` to ``end`` through the apex (absolute x, z).

    The toe-off pose is the flat pose rotated about the toe by ``q_b``, the heel-strike pose the
    landing pose rotated about the heel by ``-q_f`` (SPEC 3 errata 1 and 6). ``via``: extra
    in-air ankle knots (x, z), e.g. above an obstacle's corners (pivot contact); each gets the
    time at which x, linear between toe-off, apex and heel strike, reaches it. ``after``:
    the next swing's landing (:func:`rolls`).
    """
    g = foot_geometry(params)
    q_b, q_f = foot_angles(params, end.x_m - start.x_m)
    toe, heel = rolls(start, end, after)
    q_b, q_f = q_b * toe, q_f * heel
    a0 = g.flat_ankle(start.x_m, start.height_m, start.slope_rad)
    toe = g.toe(a0[0], a0[1], start.slope_rad)
    a_b = rotate(a0, toe, q_b)
    a_e = g.flat_ankle(end.x_m, end.height_m, end.slope_rad)
    heel = g.heel(a_e[0], a_e[1], end.slope_rad)
    a_f = rotate(a_e, heel, -q_f)
    if not (a_b[0] < apex_x_m < a_f[0] or a_b[0] == apex_x_m == a_f[0]
            or a_f[0] < apex_x_m < a_b[0]):  # (a side step; a step back)
        raise PlanningError(
            f'step {step}: the swing apex x {apex_x_m:.4f} m must lie strictly between the '
            f'toe-off ankle x {a_b[0]:.4f} m and the heel-strike ankle x {a_f[0]:.4f} m '
            f'(swing of {end.x_m - start.x_m:.4f} m: too short for the foot angles?)',
            name='swing.apex_x_m', step=step)
    if not apex_z_m > max(a_b[1], a_f[1]):
        raise PlanningError(
            f'step {step}: the swing apex height {apex_z_m:.4f} m must be above both contact '
            f'ankle heights ({a_b[1]:.4f} m, {a_f[1]:.4f} m)', name='swing.apex_height_m',
            step=step)
    phases = StepTimes.of(params.timing)
    times = phases.knots_s
    xs = [a_b[0], apex_x_m, a_f[0]]
    extra = []
    for x, z in via:
        if not (a_b[0] < x < a_f[0] and abs(x - apex_x_m) > 1e-6):
            raise PlanningError(f'step {step}: the extra swing knot x {x:.4f} m must lie '
                                f'between toe-off ({a_b[0]:.4f} m) and heel strike '
                                f'({a_f[0]:.4f} m)', name='swing.apex_x_m', step=step)
        extra.append((float(np.interp(x, xs, times[1:4])), float(x), float(z)))
    landing = _landing_knot(params, times[3], a_f)
    if landing is not None and all(v[0] < landing[0] - MIN_VIA_GAP_S for v in extra):
        extra.append(landing)   # (an obstacle's knot nearer the landing keeps its place)
    return SwingKnots(
        times_s=times,
        x_m=(a0[0], a_b[0], apex_x_m, a_f[0], a_e[0]),
        z_m=(a0[1], a_b[1], apex_z_m, a_f[1], a_e[1]),
        pitch_rad=(start.slope_rad, start.slope_rad + q_b, end.slope_rad - q_f, end.slope_rad),
        toe_pivot=Pivot(toe[0], toe[1], a0[0], a0[1], start.slope_rad),
        heel_pivot=Pivot(heel[0], heel[1], a_e[0], a_e[1], end.slope_rad),
        via=tuple(extra), end_s=phases.end_s)


@dataclass(frozen=True)
class SwingTrajectory:
    """
    One swing: pitch, x and z as PPolys on [0, T_c + T_d], and the pivot intervals.

    Inside a pivot interval x and z are given exactly by the pivot (the PPolys hold a cubic
    Hermite stand-in there, matching position and velocity at its ends). Before heel-off and
    after foot flat (``timing.contact_overlap_s``) the foot rests: the PPolys are constant.
    """

    knots: SwingKnots
    x: PPoly
    z: PPoly
    pitch: PPoly
    pivots: tuple           # ((t0, t1, Pivot), ...)


def _pitch_pivot(params: GaitParams, k: SwingKnots) -> PPoly:
    """
    Return the pitch for the pivot contact.

    The method's curve with the toe-off and heel-strike angles as extrema (zero velocity there;
    zero acceleration too for method 3).
    """
    method, times, p = params.walk.method, k.pitch_times_s, k.pitch_rad
    if method == 1:
        via = params.walk.via_velocities
        return ip.hermite(times, p, [0.0, via[6], via[7], 0.0])
    if method == 2:
        return ip.hermite(times, p, ip.heuristic_velocities(times, p))
    ends = ip.BOUNDARY_CONDITIONS[params.walk.boundary]
    still = [(1, 0.0), (2, 0.0)]
    return ip.concatenate([
        ip.c2_spline(times[0:2], p[0:2], ends, still),
        ip.c2_spline(times[1:3], p[1:3], still, still),
        ip.c2_spline(times[2:4], p[2:4], still, ends),
    ])


def _pivot_states(pivot: Pivot, pitch: PPoly, t):
    return pivot.state(pitch(t), pitch(t, 1), pitch(t, 2))


def _at_rest(k: SwingKnots, channels) -> tuple:
    """Return ``channels`` held at their first and last values on the window's rest ends."""
    t0, t1, end = k.times_s[0], k.times_s[-1], k.window_end_s
    out = []
    for pp in channels:
        pieces = [pp]
        if t0 > 0.0:
            pieces.insert(0, ip.constant(0.0, t0, float(pp(t0))))
        if end > t1:
            pieces.append(ip.constant(t1, end, float(pp(t1))))
        out.append(pieces[0] if len(pieces) == 1 else ip.concatenate(pieces))
    return tuple(out)


def _obstacle_knots(params: GaitParams, k: SwingKnots) -> tuple:
    """Return the in-air knots of ``k`` other than its landing knot."""
    landing = _landing_knot(params, k.times_s[3], (k.x_m[3], k.z_m[3]))
    return tuple(v for v in k.via if landing is None or v != landing)


def swing_trajectory(params: GaitParams, k: SwingKnots) -> SwingTrajectory:
    """Interpolate one swing with the method and contact model of ``params``."""
    walk = params.walk
    times = k.times_s
    via = np.asarray(walk.via_velocities)
    if walk.contact == 'knots':
        x, z, pitch = _at_rest(k, (
            ip.interpolate(times, k.x_m, walk.method, walk.boundary, via[0:3]),
            ip.interpolate(times, k.z_m, walk.method, walk.boundary, via[3:6]),
            ip.interpolate(k.pitch_times_s, k.pitch_rad, walk.method, walk.boundary,
                           via[6:8])))
        return SwingTrajectory(knots=k, x=x, z=z, pitch=pitch, pivots=())
    pitch = _pitch_pivot(params, k)
    t_0, t_d, t_c, t_e = times[0], times[1], times[3], times[4]
    toe_d = _pivot_states(k.toe_pivot, pitch, t_d)
    heel_c = _pivot_states(k.heel_pivot, pitch, t_c)
    toe_0 = _pivot_states(k.toe_pivot, pitch, t_0)
    heel_e = _pivot_states(k.heel_pivot, pitch, t_e)
    channels = []
    for axis, values, via_m in ((0, k.x_m, via[1]), (1, k.z_m, via[4])):
        b, f = toe_d[axis], heel_c[axis]
        seg = sorted(list(zip(times[1:4], values[1:4])) + [(v[0], v[1 + axis]) for v in k.via])
        seg_t, seg_y = [p[0] for p in seg], [p[1] for p in seg]
        if walk.method == 3:
            swing = ip.c2_spline(seg_t, seg_y, [(1, b[1]), (2, b[2])], [(1, f[1]), (2, f[2])])
        else:
            v = ip.heuristic_velocities(seg_t, seg_y)
            if walk.method == 1 and not _obstacle_knots(params, k):
                v[seg_t.index(times[2])] = via_m   # the given apex velocity
            swing = ip.hermite(seg_t, seg_y, [b[1]] + list(v[1:-1]) + [f[1]])
        channels.append(ip.concatenate([
            ip.hermite([t_0, t_d], [toe_0[axis][0], b[0]], [toe_0[axis][1], b[1]]),
            swing,
            ip.hermite([t_c, t_e], [f[0], heel_e[axis][0]], [f[1], heel_e[axis][1]]),
        ]))
    x, z, pitch = _at_rest(k, (channels[0], channels[1], pitch))
    return SwingTrajectory(knots=k, x=x, z=z, pitch=pitch,
                           pivots=((t_0, t_d, k.toe_pivot), (t_c, t_e, k.heel_pivot)))


@dataclass(frozen=True)
class PeriodicHip:
    """
    The periodic hip of steady walking (SPEC 3 erratum 3), for one step length.

    ``x(t) = anchor_x_m + x_periodic(t) + drift t`` and ``z(t) = z_periodic(t)``, with t from
    the start of a swing whose support ankle is at ``anchor_x_m + step_length_m``.
    """

    x_periodic: PPoly
    z_periodic: PPoly
    drift_m_per_s: float

    def x(self, t0, t1, dt, anchor_x_m) -> PPoly:
        """Return x on ``[t0, t1]`` (walk time) for a periodic phase starting at ``dt``."""
        pp = ip.shifted(self.x_periodic, dt, anchor_x_m, t0, t1)
        c = pp.c.copy()
        c[2] += self.drift_m_per_s
        c[3] += self.drift_m_per_s * (pp.x[:-1] - dt)
        return PPoly.construct_fast(c, pp.x, extrapolate=False)

    def z(self, t0, t1, dt) -> PPoly:
        """Return z on ``[t0, t1]`` (walk time) for a periodic phase starting at ``dt``."""
        return ip.shifted(self.z_periodic, dt, 0.0, t0, t1)

    def state(self, t: float, dt: float, anchor_x_m: float) -> Tuple[Jet3, Jet3]:
        """Return ((x, x', x''), (z, z', z'')) at walk time ``t``."""
        tau = t - dt
        x = self.x_periodic
        z = self.z_periodic
        return ((anchor_x_m + float(x(tau)) + self.drift_m_per_s * tau,
                 float(x(tau, 1)) + self.drift_m_per_s, float(x(tau, 2))),
                (float(z(tau)), float(z(tau, 1)), float(z(tau, 2))))


def _periodic(t, y, drift, method):
    """Periodic curve through ``y`` (its last value one period's drift above the first)."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    base = y - drift * (t - t[0])
    if method == 3:
        return ip.periodic_spline(t, base)
    period = t[-1] - t[0]
    wrapped_t = np.concatenate([[t[-2] - period], t, [t[1] + period]])
    wrapped_y = np.concatenate([[y[-2] - drift * period], y, [y[1] + drift * period]])
    v = ip.heuristic_velocities(wrapped_t, wrapped_y)[1:-1] - drift
    pp = ip.hermite(t, base, v)
    return PPoly(pp.c, pp.x, extrapolate='periodic')


@functools.lru_cache(maxsize=64)
def periodic_hip(params: GaitParams, step_length_m: float) -> PeriodicHip:
    """
    Return the periodic hip for steps of ``step_length_m``.

    The offsets ``x_sd``, ``x_ed`` scale with the step length (they are given for D_s).
    Memoised (parameters and step length): re-plans with the same parameters share it.
    """
    t, hip = StepTimes.of(params.timing), params.hip
    scale = step_length_m / params.step.length_m
    x_sd, x_ed = hip.liftoff_offset_m * scale, hip.touchdown_offset_m * scale
    d = step_length_m
    drift = d / t.period_s
    x_periodic = _periodic([0.0, t.double_support_end_s, t.period_s],
                           [x_ed, d - x_sd, d + x_ed], drift, params.walk.method)
    z_periodic = _periodic([0.5 * t.double_support_end_s, t.single_support_middle_s,
                            t.period_s + 0.5 * t.double_support_end_s],
                           [hip.min_height_m, hip.max_height_m, hip.min_height_m], 0.0,
                           params.walk.method)
    return PeriodicHip(x_periodic, z_periodic, drift)


@dataclass(frozen=True)
class StepPlan:
    """The paper's single walking step in its own frame (swing ankle from 0 to 2 D_s)."""

    params: GaitParams
    swing: SwingTrajectory
    hip: PeriodicHip

    @property
    def duration_s(self) -> float:
        """Return T_c + T_d."""
        return self.swing.knots.window_end_s

    def sample(self, t_s):
        """Return (n, 6, 3): ankle x, z, pitch, hip x, z, pitch; position, velocity, accel."""
        t = np.clip(np.asarray(t_s, dtype=float), 0.0, self.duration_s)
        x, z = self.swing.x, self.swing.z
        out = np.zeros((len(t), 6, 3))
        for order in range(3):
            out[:, 0, order] = x(t, order)
            out[:, 1, order] = z(t, order)
            out[:, 2, order] = self.swing.pitch(t, order)
        for t0, t1, pivot in self.swing.pivots:
            inside = (t >= t0) & (t <= t1)
            p = [self.swing.pitch(t[inside], order) for order in range(3)]
            px, pz = pivot.state(*p)
            out[inside, 0, :] = np.column_stack(px)
            out[inside, 1, :] = np.column_stack(pz)
        hx = self.hip.x(0.0, self.duration_s, 0.0, 0.0)
        hz = self.hip.z(0.0, self.duration_s, 0.0)
        for order in range(3):
            out[:, 3, order] = hx(t, order)
            out[:, 4, order] = hz(t, order)
        return out


def plan_step(params: GaitParams) -> StepPlan:
    """Plan the paper's single step on level ground (SPEC 3 frame and Table I knots)."""
    d = params.step.length_m
    k = swing_knots(params, Foothold(0.0, 0.0, 0.0), Foothold(2.0 * d, 0.0, 0.0),
                    params.swing.apex_x_m, params.swing.apex_height_m)
    return StepPlan(params, swing_trajectory(params, k), periodic_hip(params, d))
