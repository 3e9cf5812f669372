"""
Walks of N steps (SPEC 6-7): feet, hip, joints and ZMP over the whole walk, ready to sample.

A walk of N steps advances the hip by N step lengths D. It has N + 1 swings: the first (right
foot) and the last bring a foot from beside the other to one step ahead (half steps, D), the
others are full steps (2 D). Swing s starts at s T_c; the walk lasts N T_c + T_c + T_d. The hip
is at rest at both ends, follows the periodic hip from the end of the first swing's single
support to the start of the last swing, and joins these with C2 (method 3) or C1 pieces.
"""

from dataclasses import dataclass, replace
import math
import threading

import numpy as np
from scipy.interpolate import PPoly

from . import interpolation as ip
from .body import shipped_body
from .errors import ParameterError, PlanningError
from .foot import Pivot, pivot_state
from .legs import JOINT_NAMES, leg_ik_derivatives, reach
from .params import GaitParams, MAX_STEPS, StepTimes
from .stability import contact_intervals, contact_points, Stability, stability, support, zmp_x
from .step import foot_geometry, Foothold, periodic_hip
from .swings import plan_swing
from .terrain import Ground, place_footholds
from .zmp_hip import fit_hip_x

CARTESIAN_CHANNELS = ('left_ankle_x', 'left_ankle_z', 'left_foot_pitch', 'right_ankle_x',
                      'right_ankle_z', 'right_foot_pitch', 'hip_x', 'hip_z', 'hip_pitch')
#: The first release's names of the Cartesian foot pitch (the ankle joint's name since SPEC 15).
LEGACY_CHANNEL_NAMES = {'left_ankle_pitch': 'left_foot_pitch',
                        'right_ankle_pitch': 'right_foot_pitch'}
#: What a request of the first release (no hip.mode) was planned with.
FIRST_RELEASE_PARAMS = {'hip.mode': 'offsets', 'walk.allow_infeasible': True}
FEET = ('left', 'right')
#: Sampling interval of the whole-walk checks (reach, stability), phase boundaries added.
WALK_CHECK_INTERVAL_S = 0.005
#: hip.mode zmp: the hip comes to rest this long after the last foot is flat (it decelerates
#: with the ZMP inside the feet side by side).
STOP_SETTLE_S = 0.5
#: The feasibility check's samples are kept for the figures up to this many (20 s of walk):
#: a 500-step walk's would hold 30 MB for as long as the plan lives.
KEEP_CHECK_SAMPLES = 4000
# A walk to a goal of at most this many steps whose plan is infeasible is planned again with
# up to EXTRA_STEPS more (shorter) steps: a short walk's equal steps can be as long as the feet
# (heel + toe), which leaves no double support to carry the stop.
RETRY_MAX_STEPS = 8
EXTRA_STEPS = 2
#: Names of the paths of :meth:`WalkPlan.paths`: (name, position column, lateral offset sign).
PATHS = (('hip', 6, 0.0), ('left_ankle', 0, 1.0), ('right_ankle', 3, -1.0))


def _pp_to_mapping(pp: PPoly) -> dict:
    return {'x': pp.x.tolist(), 'c': pp.c.tolist()}


def _pp_from_mapping(m) -> PPoly:
    return PPoly(np.asarray(m['c'], dtype=float), np.asarray(m['x'], dtype=float),
                 extrapolate=False)


@dataclass(frozen=True)
class BoundaryState:
    """
    The state of a running walk at a step boundary, where a new plan may take over.

    The rear foot is flat and about to swing; the front foot is finishing its heel strike,
    whose remaining motion (``front_*`` on ``[0, front_tail_s]``) the new plan inherits.
    """

    time_s: float
    rear_foot: str
    rear: Foothold
    front: Foothold
    hip_x: tuple
    hip_z: tuple
    front_x: PPoly
    front_z: PPoly
    front_pitch: PPoly
    front_pivot: Pivot = None
    origin_x_m: float = 0.0
    front_index: int = 0

    @property
    def front_tail_s(self) -> float:
        """Return how long the front foot still moves after the boundary."""
        return float(self.front_x.x[-1])

    def to_mapping(self) -> dict:
        """Return a YAML/JSON-able mapping (see :meth:`from_mapping`)."""
        def floats(values):
            return [float(v) for v in values]  # plain floats: yaml.safe_dump refuses numpy's

        p = self.front_pivot
        return {
            'time_s': float(self.time_s), 'rear_foot': self.rear_foot,
            'rear': floats([self.rear.x_m, self.rear.height_m, self.rear.slope_rad]),
            'front': floats([self.front.x_m, self.front.height_m, self.front.slope_rad]),
            'hip_x': floats(self.hip_x), 'hip_z': floats(self.hip_z),
            'front_x': _pp_to_mapping(self.front_x), 'front_z': _pp_to_mapping(self.front_z),
            'front_pitch': _pp_to_mapping(self.front_pitch),
            'front_pivot': None if p is None else floats(
                [p.center_x_m, p.center_z_m, p.ankle_ref_x_m, p.ankle_ref_z_m, p.pitch_ref_rad]),
            'origin_x_m': float(self.origin_x_m), 'front_index': int(self.front_index),
        }

    @classmethod
    def from_mapping(cls, m) -> 'BoundaryState':
        """Rebuild a state written by :meth:`to_mapping`."""
        return cls(time_s=float(m['time_s']), rear_foot=m['rear_foot'],
                   rear=Foothold(*map(float, m['rear'])), front=Foothold(*map(float, m['front'])),
                   hip_x=tuple(map(float, m['hip_x'])), hip_z=tuple(map(float, m['hip_z'])),
                   front_x=_pp_from_mapping(m['front_x']), front_z=_pp_from_mapping(m['front_z']),
                   front_pitch=_pp_from_mapping(m['front_pitch']),
                   front_pivot=None if m['front_pivot'] is None else Pivot(
                       *map(float, m['front_pivot'])),
                   origin_x_m=float(m['origin_x_m']), front_index=int(m['front_index']))


@dataclass(frozen=True)
class Samples:
    """Sampled walk: rows are times, columns channels (CARTESIAN_CHANNELS, JOINT_NAMES)."""

    t_s: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    joint_position: np.ndarray
    joint_velocity: np.ndarray
    joint_acceleration: np.ndarray
    zmp_x_m: np.ndarray


@dataclass(frozen=True)
class _FootTrack:
    """One foot over the whole walk; pivots as arrays (t0, t1, cx, cz, rx, rz, p_ref)."""

    x: PPoly
    z: PPoly
    pitch: PPoly
    pivots: np.ndarray


def _track(pieces, pivots) -> _FootTrack:
    return _FootTrack(x=ip.concatenate([p[0] for p in pieces]),
                      z=ip.concatenate([p[1] for p in pieces]),
                      pitch=ip.concatenate([p[2] for p in pieces]),
                      pivots=np.array(pivots, dtype=float).reshape(-1, 7))


def _pivot_row(t0, t1, pivot: Pivot, dx_m=0.0):
    """Return the pivot row of ``pivot`` moved forward by ``dx_m`` (the arm does not change)."""
    return (t0, t1, pivot.center_x_m + dx_m, pivot.center_z_m,
            pivot.ankle_ref_x_m - pivot.center_x_m, pivot.ankle_ref_z_m - pivot.center_z_m,
            pivot.pitch_ref_rad)


class WalkPlan:
    """
    A planned walk: sample it at any times (seconds from the walk start).

    Built by :func:`plan_walk`; immutable once built.
    """

    def __init__(self, *, params, request, footholds, swing_feet, tracks, hip, duration_s,
                 num_steps, ground, check_report, initial_margin_m=None):
        self.params: GaitParams = params
        self.request: dict = request
        self.footholds = tuple(footholds)
        self.swing_feet = tuple(swing_feet)
        self.duration_s = float(duration_s)
        self.num_steps = int(num_steps)
        self.ground = ground
        #: The phase times of every swing (from its start).
        self.step_times = StepTimes.of(params.timing)
        self._tracks = tracks
        self._hip = hip
        self._merged = ip.merge([tracks[0].x, tracks[0].z, tracks[0].pitch, tracks[1].x,
                                 tracks[1].z, tracks[1].pitch, hip[0], hip[1], hip[2]])
        self._d1 = self._merged.derivative(1)
        self._d2 = self._merged.derivative(2)
        self.contact_report = check_report
        #: The longest hip-ankle distance of either leg on the check grid (set by the planner's
        #: reach check, which refuses a walk that reaches thigh + shank).
        self.max_reach_m: float = None
        self._initial_margin_m = initial_margin_m
        #: Why the robot could not execute the walk (None: feasible; set by the planner's
        #: feasibility check, which refuses such a walk unless walk.allow_infeasible).
        self.infeasibility: str = None
        #: The figures of that check (a :class:`Feasibility`).
        self.feasibility: Feasibility = None
        self._check_samples: Samples = None
        self._stability: Stability = None
        self._summary: dict = None
        self._lazy_lock = threading.Lock()

    # -- figures (computed on first use: a plan is ready to stream before them) ----------
    def check_times_s(self) -> np.ndarray:
        """Return the times of the whole-walk checks: every 5 ms and every phase boundary."""
        t = self.step_times
        starts = self.swing_start_s
        phases = np.concatenate([starts, starts + t.double_support_end_s, starts + t.period_s,
                                 [self.duration_s]])
        return np.union1d(np.arange(0.0, self.duration_s, WALK_CHECK_INTERVAL_S), phases)

    def _figures(self):
        with self._lazy_lock:
            if self._summary is None:
                checks, self._check_samples = self._check_samples, None
                if checks is None:
                    checks = self.sample(self.check_times_s())
                st = stability(self, checks)
                if self._initial_margin_m is not None:
                    st = replace(st, initial_margin_m=self._initial_margin_m)
                self._stability = st
                summary = _summary(self, checks)
                if self._initial_margin_m is not None:
                    summary['initial_margin_m'] = self._initial_margin_m
                self._summary = summary

    @property
    def stability(self) -> Stability:
        """Return the ZMP stability figures of the walk (SPEC 8)."""
        if self._stability is None:
            self._figures()
        return self._stability

    @property
    def summary(self) -> dict:
        """Return the summary of the walk: duration, steps, margins, maxima."""
        if self._summary is None:
            self._figures()
        return self._summary

    # -- timing -------------------------------------------------------------------------
    @property
    def num_swings(self) -> int:
        """Return the number of swings (num_steps + 1 for a walk from rest)."""
        return len(self.swing_feet)

    @property
    def swing_start_s(self) -> np.ndarray:
        """Return the start time of every swing."""
        return self.step_times.start_s(np.arange(self.num_swings))

    @property
    def start_x_m(self) -> float:
        """Return where the hip starts."""
        return float(self._hip[0](0.0))

    @property
    def goal_x_m(self) -> float:
        """Return where the hip ends (feet side by side under it)."""
        return float(self._hip[0](self.duration_s))

    # -- sampling -----------------------------------------------------------------------
    def sample_cartesian(self, t_s):
        """
        Return position, velocity, acceleration (n, 9) of CARTESIAN_CHANNELS at ``t_s``.

        Times are clamped to [0, duration]; after the end the robot stands still.
        """
        t_in = np.atleast_1d(np.asarray(t_s, dtype=float))
        t = np.clip(t_in, 0.0, self.duration_s)
        pos, vel, acc = self._pivoting(t, (self._merged(t), self._d1(t), self._d2(t)))
        after = t_in > self.duration_s
        vel[after] = 0.0
        acc[after] = 0.0
        return pos, vel, acc

    def positions(self, t_s) -> np.ndarray:
        """
        Return the Cartesian positions, shape (n, 9), at ``t_s`` (clamped to the walk).

        The position part of :meth:`sample_cartesian`, at a third of its cost.
        """
        t = np.clip(np.atleast_1d(np.asarray(t_s, dtype=float)), 0.0, self.duration_s)
        return self._pivoting(t, (self._merged(t),))[0]

    def _pivoting(self, t, values):
        """
        Put the exact pivot kinematics into the ankle x and z of ``values`` (in place).

        ``values`` holds position[, velocity, acceleration] (n, 9) at clamped times ``t``;
        inside a pivot interval the ankle follows the pitch (the PPolys hold a stand-in).
        """
        for foot, track in enumerate(self._tracks):
            if not len(track.pivots):
                continue
            rows = track.pivots
            idx = np.searchsorted(rows[:, 0], t, side='right') - 1
            inside = idx >= 0
            inside[inside] = t[inside] <= rows[idx[inside], 1] + 1e-9
            if not inside.any():
                continue
            r = rows[idx[inside]]
            col = 3 * foot
            pitch = [v[inside, col + 2] for v in values] + [0.0] * (3 - len(values))
            x, z = pivot_state(*pitch, r[:, 2], r[:, 3], r[:, 4], r[:, 5], r[:, 6])
            for order, v in enumerate(values):
                v[inside, col], v[inside, col + 1] = x[order], z[order]
        return values

    def sample(self, t_s) -> Samples:
        """Sample every channel, joint and the ZMP at ``t_s`` (clamped to [0, duration])."""
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        pos, vel, acc = self.sample_cartesian(t)
        states = leg_states(self.params, pos, vel, acc)
        joints = [np.empty((len(t), 6)) for _ in range(3)]
        for foot, state in enumerate(states):
            for j, joint in enumerate((state.hip, state.knee, state.ankle)):
                for order in range(3):
                    joints[order][:, 3 * foot + j] = joint[order]
        zmp = zmp_x(self.params, pos, acc, states, support(contact_points(self, t, pos)))
        return Samples(t_s=t, position=pos, velocity=vel, acceleration=acc,
                       joint_position=joints[0], joint_velocity=joints[1],
                       joint_acceleration=joints[2], zmp_x_m=zmp)

    def at_time(self, t_s: float) -> Samples:
        """Sample the walk at one time."""
        return self.sample(np.array([t_s]))

    def grid(self, rate_hz: float) -> np.ndarray:
        """Return the sample times k / rate covering the walk (the last one >= duration)."""
        n = int(math.ceil(self.duration_s * rate_hz - 1e-9)) + 1
        return np.arange(n) / rate_hz

    def event_times(self) -> np.ndarray:
        """Return the inner times where a piece of the walk begins or ends (knots, phases)."""
        starts = self.swing_start_s
        times = np.concatenate([starts + dt for dt in self.step_times.knots_s]
                               + [self._merged.x])
        return np.unique(times[(times > 1e-9) & (times < self.duration_s - 1e-9)])

    def jumps(self, t_s, eps_s: float = 1e-8) -> dict:
        """
        Return the largest change of each sampled quantity across ``t_s +- eps_s``.

        A continuous quantity changes by about ``2 eps_s`` times its derivative; a jump by
        its size.
        """
        t = np.asarray(t_s, dtype=float)
        a, b = self.sample(t - eps_s), self.sample(t + eps_s)
        return {name: float(np.abs(getattr(a, name) - getattr(b, name)).max(initial=0.0))
                for name in ('position', 'velocity', 'acceleration', 'joint_position',
                             'joint_velocity', 'joint_acceleration')}

    def contacts(self, t_s):
        """Return, per foot, arrays (lo, hi) of the contact interval in x (NaN: in the air)."""
        s = self.sample(t_s)
        return contact_intervals(self, s)

    def paths(self, max_poses: int = 2000, interval_s: float = 0.05, names=None) -> dict:
        """
        Return the hip and ankle paths: name -> (t (n,), xyz (n, 3), pitch (n,)).

        Poses every ``interval_s``, spaced wider on long walks to keep at most ``max_poses``.
        ``names`` picks some of ``hip``, ``left_ankle``, ``right_ankle`` (default: all).
        """
        known = [name for name, _, _ in PATHS]
        if names is not None and not set(names) <= set(known):
            raise ValueError(f'names = {names!r}: must be some of {known}')
        n = min(int(self.duration_s / interval_s) + 1, max_poses)
        t = np.linspace(0.0, self.duration_s, max(n, 2))
        pos = self.positions(t)
        half = 0.5 * self.params.leg.hip_width_m
        out = {}
        for name, col, side in PATHS:
            if names is None or name in names:
                xyz = np.column_stack([pos[:, col], np.full(len(t), side * half), pos[:, col + 1]])
                out[name] = (t, xyz, pos[:, col + 2])
        return out

    # -- takeover -----------------------------------------------------------------------
    def boundary_times_s(self) -> np.ndarray:
        """Return the step boundaries at which a new plan may take over (swing starts > 0)."""
        return self.swing_start_s[1:]

    def boundary_state(self, t_s: float):
        """Return the state at the first step boundary at or after ``t_s``, or None."""
        times = self.boundary_times_s()
        later = np.nonzero(times >= t_s - 1e-12)[0]
        if not len(later):
            return None
        s = int(later[0]) + 1
        t_b = float(times[later[0]])
        rear = self.swing_feet[s]
        front = 1 - rear
        tail = self.step_times.double_support_end_s
        track = self._tracks[front]

        def cut(pp):
            return ip.shifted(ip.restrict(pp, t_b, t_b + tail), -t_b)

        pivot = None
        rows = track.pivots
        hit = np.nonzero((rows[:, 0] <= t_b + 1e-12) & (rows[:, 1] >= t_b + tail - 1e-12))[0]
        if len(hit):
            r = rows[hit[0]]
            pivot = Pivot(r[2], r[3], r[2] + r[4], r[3] + r[5], r[6])
        state = self.sample_cartesian(np.array([t_b]))
        hip_x = tuple(float(v[0, 6]) for v in state)
        hip_z = tuple(float(v[0, 7]) for v in state)
        return BoundaryState(
            time_s=t_b, rear_foot=FEET[rear], rear=self.footholds[s], front=self.footholds[s + 1],
            hip_x=hip_x, hip_z=hip_z, front_x=cut(track.x), front_z=cut(track.z),
            front_pitch=cut(track.pitch), front_pivot=pivot, origin_x_m=self.ground.origin_x_m,
            front_index=self._foothold_index(s + 1))

    def _foothold_index(self, j):
        start = self.request.get('start')
        base = 0 if start is None else int(start['front_index']) - 1
        return base + j - 1 if j >= 1 else 0


# -- planning ---------------------------------------------------------------------------
def leg_states(params, pos, vel, acc):
    """Return the :class:`LegState` of the left and right leg for Cartesian samples."""
    leg = params.leg
    return [leg_ik_derivatives(
        (pos[:, 6], vel[:, 6], acc[:, 6]), (pos[:, 7], vel[:, 7], acc[:, 7]),
        (pos[:, col], vel[:, col], acc[:, col]),
        (pos[:, col + 1], vel[:, col + 1], acc[:, col + 1]),
        (pos[:, col + 2], vel[:, col + 2], acc[:, col + 2]),
        leg.thigh_length_m, leg.shank_length_m) for col in (0, 3)]


def with_hip_x(plan: WalkPlan, hip_x: PPoly) -> WalkPlan:
    """Return ``plan`` with another hip x (same feet, hip z and pitch)."""
    return WalkPlan(params=plan.params, request=plan.request, footholds=plan.footholds,
                    swing_feet=plan.swing_feet, tracks=plan._tracks,
                    hip=(hip_x, plan._hip[1], plan._hip[2]), duration_s=plan.duration_s,
                    num_steps=plan.num_steps, ground=plan.ground,
                    check_report=plan.contact_report, initial_margin_m=plan._initial_margin_m)


def _steps_for(distance_m, step_length_m):
    n = int(math.ceil(distance_m / step_length_m - 1e-9))
    return max(n, 0)


def _feet_tracks(params, footholds, swings, swing_feet, duration_s, start):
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
                pivots.append(_pivot_row(0.0, tail, start.front_pivot))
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
                pivots.append(_pivot_row(t0 + a, t0 + b, pivot, x0))
            t = t0 + swing.knots.times_s[-1]
            hold = footholds[min(s + 2, len(footholds) - 1)]
        if duration_s > t + 1e-12:
            ax, az = g.flat_ankle(hold.x_m, hold.height_m, hold.slope_rad)
            pieces.append((ip.constant(t, duration_s, ax), ip.constant(t, duration_s, az),
                           ip.constant(t, duration_s, hold.slope_rad)))
        tracks.append(_track(pieces, pivots))
    return tracks


def _hip(params, footholds, num_swings, step_length_m, duration_s, hip_start):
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
    x_end = (footholds[-1].x_m, 0.0, 0.0)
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


def plan_walk(params: GaitParams, start_x_m: float = 0.0, goal_x_m: float = None,
              start: BoundaryState = None) -> WalkPlan:
    """
    Plan a walk that ends standing at rest with the hip at ``goal_x_m``.

    Parameters
    ----------
    params : GaitParams
        Validated parameters.
    start_x_m : float
        Where the robot stands (hip and both feet) before the walk; ignored with ``start``.
    goal_x_m : float, optional
        Final hip x. ``None``: ``walk.num_steps`` steps of ``step.length_m``. Otherwise the
        smallest step count that keeps every step <= ``step.length_m``; when that walk (of at
        most RETRY_MAX_STEPS steps) is infeasible, up to EXTRA_STEPS more, shorter, steps are
        tried, and the first error is raised if none is feasible.
    start : BoundaryState, optional
        Take over a running walk at this step boundary (its time is the new walk's t = 0).

    Raises
    ------
    ParameterError
        When the legs cannot reach a planned pose or the request breaks a rule.
    PlanningError
        When the terrain or the foot geometry makes a step impossible (names the step).

    """
    if not all(math.isfinite(v) for v in (start_x_m, 0.0 if goal_x_m is None else goal_x_m)):
        raise ParameterError('goal_x_m' if goal_x_m is not None and not math.isfinite(
            goal_x_m) else 'start_x_m', goal_x_m, 'must be a finite number')
    request = {'params': params.to_mapping(), 'start_x_m': float(start_x_m),
               'goal_x_m': None if goal_x_m is None else float(goal_x_m),
               'start': None if start is None else start.to_mapping()}
    chosen = params
    initial_margin = None
    if params.hip.optimize_offsets or params.hip.mode == 'optimized':
        from .stability import optimize_offsets
        result = optimize_offsets(params, start_x_m=start_x_m, goal_x_m=goal_x_m, start=start)
        chosen = params.with_overrides({'hip.liftoff_offset_m': result.liftoff_offset_m,
                                        'hip.touchdown_offset_m': result.touchdown_offset_m})
        initial_margin = result.initial_margin_m
    count = (params.walk.num_steps if goal_x_m is None
             else _step_count(params, goal_x_m, start_x_m if start is None else None, start))
    first_error = None
    retry = goal_x_m is not None and 0 < count <= RETRY_MAX_STEPS
    for extra in range(EXTRA_STEPS + 1 if retry else 1):
        try:
            return _build(chosen, request, start_x_m, goal_x_m, start, initial_margin,
                          count + extra if count else 0)
        except PlanningError as exc:
            first_error = first_error or exc
    raise first_error


def _step_count(params, goal_x_m, rest_x_m, start) -> int:
    """Return the smallest step count to ``goal_x_m`` with steps <= ``step.length_m``."""
    length = params.step.length_m
    front_x = rest_x_m if start is None else start.front.x_m
    distance = goal_x_m - front_x
    n = _steps_for(distance, length)
    if n > MAX_STEPS:
        raise ParameterError('walk.num_steps', n, f'the walk of {distance:.3f} m would need '
                             f'{n} steps of at most step.length_m = {length:g} m; at most '
                             f'{MAX_STEPS}')
    if start is None and n == 0:
        raise ParameterError('goal_x_m', goal_x_m, f'must lie ahead of the start x '
                             f'({front_x:g}) for a walk from rest')
    return n


def _build(params, request, start_x_m, goal_x_m, start, initial_margin_m,
           num_steps) -> WalkPlan:
    """Assemble and check the walk of ``num_steps`` steps to ``goal_x_m`` (None: default)."""
    length = params.step.length_m
    geometry = foot_geometry(params)
    if start is None:
        origin = float(start_x_m)
        front_x = origin
        ground = Ground(params.terrain, origin, length)
        h0, q0 = (ground.foothold(0, origin) if params.terrain.type != 'rough' else (0.0, 0.0))
        rear = front = Foothold(origin, h0, q0)
        first_index = 0
        hip_start = ((origin, 0.0, 0.0), (params.hip.min_height_m + h0, 0.0, 0.0))
    else:
        origin = start.origin_x_m
        rear, front = start.rear, start.front
        front_x = front.x_m
        ground = Ground(params.terrain, origin, length)
        first_index = start.front_index
        hip_start = (start.hip_x, start.hip_z)
    n = num_steps
    step = length if goal_x_m is None or n == 0 else (goal_x_m - front_x) / n
    footholds = [rear, front]
    landings = [front_x + j * step for j in range(1, n + 1)]
    if len(ground.boxes()):
        landings = place_footholds(front_x, front_x + n * step, length, ground.boxes(),
                                   geometry.heel_length_m, geometry.toe_length_m,
                                   params.terrain.clearance_m, params.step.max_length_m,
                                   goal_fixed=goal_x_m is not None)
        n = len(landings)
    ground.require_footholds(first_index + n, first_index)
    for j, x in enumerate(landings, 1):
        h, q = ground.foothold(first_index + j, x)
        footholds.append(Foothold(x, h, q))
    num_swings = n + 1
    if start is None:
        swing_feet = [1 if s % 2 == 0 else 0 for s in range(num_swings)]
    else:
        rear_foot = FEET.index(start.rear_foot)
        swing_feet = [rear_foot if s % 2 == 0 else 1 - rear_foot for s in range(num_swings)]
    duration = StepTimes.of(params.timing).walk_duration_s(num_swings)
    if params.hip.mode == 'zmp':
        duration += STOP_SETTLE_S
    swings, sinks, slips = [], [], []
    for s in range(num_swings):
        swing, (sink, slip) = plan_swing(params, ground, footholds, s, geometry)
        swings.append(swing)
        sinks.append(sink)
        slips.append(slip)
    tracks = _feet_tracks(params, footholds, swings, swing_feet, duration, start)
    hip = _hip(params, footholds, num_swings, step, duration, hip_start)
    report = {'max_sink_m': float(max(sinks)), 'max_slip_m': float(max(slips))}
    plan = WalkPlan(params=params, request=request, footholds=footholds, swing_feet=swing_feet,
                    tracks=tracks, hip=hip, duration_s=duration, num_steps=n, ground=ground,
                    check_report=report, initial_margin_m=initial_margin_m)
    if params.hip.mode == 'zmp' and not params.hip.optimize_offsets:
        hip_x = fit_hip_x(plan, hip_start[0], footholds[-1].x_m, shipped_body(),
                          params.zmp.model == 'multibody')
        plan = with_hip_x(plan, hip_x)
    t_check = plan.check_times_s()
    plan.max_reach_m = _check_reach(plan, t_check, plan.positions(t_check))
    samples = plan.sample(t_check)
    if len(t_check) <= KEEP_CHECK_SAMPLES:   # for the figures (dropped once they are made)
        plan._check_samples = samples
    plan.feasibility = _feasibility(plan, samples)
    plan.infeasibility = plan.feasibility.reason
    if plan.infeasibility is not None and not params.walk.allow_infeasible:
        raise PlanningError(plan.infeasibility + ' (walk.allow_infeasible:=true plans it anyway)')
    return plan


def _step_at(plan, t_s) -> int:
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
    reason: str = None


def _feasibility(plan, samples) -> Feasibility:
    """Return the feasibility figures of the walk and the first rule it breaks."""
    t = samples.t_s
    points = contact_points(plan, t, samples.position)
    sup = support(points)
    behind = sup.rear_x_m - samples.zmp_x_m
    ahead = samples.zmp_x_m - sup.front_x_m
    outside = np.maximum(behind, ahead)
    i = int(np.argmax(outside))
    reasons = []
    if outside[i] > plan.params.zmp.tolerance_m:
        double = not (np.isnan(points[0][0][i]) or np.isnan(points[1][0][i]))
        where = 'behind the rear end' if behind[i] >= ahead[i] else 'ahead of the front end'
        reasons.append(f'step {_step_at(plan, t[i])}: ZMP {outside[i] * 1e3:.0f} mm {where} of '
                       f"the {'double' if double else 'single'} support [{sup.rear_x_m[i]:.3f}, "
                       f'{sup.front_x_m[i]:.3f}] m at t = {t[i]:.3f} s (zmp.tolerance_m = '
                       f'{plan.params.zmp.tolerance_m:g})')
    limits = {limit.name: limit for limit in shipped_body().joint_limits}
    clearance, speed_ratio = math.inf, 0.0
    for j, name in enumerate(JOINT_NAMES):
        limit = limits.get(name)
        if limit is None:
            continue
        q, dq = samples.joint_position[:, j], samples.joint_velocity[:, j]
        low, high = q - limit.lower_rad, limit.upper_rad - q
        k = int(np.argmin(np.minimum(low, high)))
        clearance = min(clearance, float(min(low[k], high[k])))
        if min(low[k], high[k]) < 0.0:
            reasons.append(f'step {_step_at(plan, t[k])}: {name} {q[k]:.3f} rad at t = '
                           f'{t[k]:.3f} s is outside its URDF limits [{limit.lower_rad:g}, '
                           f'{limit.upper_rad:g}] rad')
        k = int(np.argmax(np.abs(dq)))
        speed_ratio = max(speed_ratio, float(abs(dq[k]) / limit.velocity_rad_s))
        if abs(dq[k]) > limit.velocity_rad_s:
            reasons.append(f'step {_step_at(plan, t[k])}: {name} turns at {abs(dq[k]):.1f} '
                           f'rad/s at t = {t[k]:.3f} s, above its URDF limit '
                           f'{limit.velocity_rad_s:g} rad/s')
    return Feasibility(float(outside[i]), clearance, speed_ratio,
                       reasons[0] if reasons else None)


def _check_reach(plan, t, pos):
    """Raise ParameterError when a leg cannot reach a pose; return the longest distance."""
    leg = plan.params.leg
    farthest_m = 0.0
    legs_m = leg.thigh_length_m + leg.shank_length_m
    shortest_m = abs(leg.thigh_length_m - leg.shank_length_m)
    for foot, name in enumerate(FEET):
        r = reach(pos[:, 6], pos[:, 7], pos[:, 3 * foot], pos[:, 3 * foot + 1])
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


def _summary(plan, s) -> dict:
    st = plan.stability
    summary = {
        'duration_s': plan.duration_s, 'num_steps': plan.num_steps,
        'num_swings': plan.num_swings, 'start_x_m': plan.start_x_m,
        'goal_x_m': plan.goal_x_m,
        'margin_m': st.margin_m, 'double_support_margin_m': st.double_support_margin_m,
        'feasible': plan.infeasibility is None, 'infeasibility': plan.infeasibility,
        'liftoff_offset_m': st.liftoff_offset_m, 'touchdown_offset_m': st.touchdown_offset_m,
        'max_sink_m': plan.contact_report['max_sink_m'],
        'max_slip_m': plan.contact_report['max_slip_m'],
    }
    for i, name in enumerate(CARTESIAN_CHANNELS):
        summary[f'max_abs_{name}_vel'] = float(np.abs(s.velocity[:, i]).max())
        summary[f'max_abs_{name}_acc'] = float(np.abs(s.acceleration[:, i]).max())
    for i, name in enumerate(JOINT_NAMES):
        summary[f'max_abs_{name}_vel'] = float(np.abs(s.joint_velocity[:, i]).max())
    return summary


def plan_from_request(request: dict) -> WalkPlan:
    """
    Re-plan the walk described by ``WalkPlan.request`` (as stored in bags).

    A request of the first release (its parameters have no ``hip.mode``) is planned as that
    release did: with the paper's offsets hip and without the feasibility check.
    """
    values = dict(request['params'])
    if 'hip.mode' not in values:
        values.update(FIRST_RELEASE_PARAMS)
    params = GaitParams.from_mapping(values)
    start = request.get('start')
    return plan_walk(params, start_x_m=float(request.get('start_x_m', 0.0)),
                     goal_x_m=request.get('goal_x_m'),
                     start=None if start is None else BoundaryState.from_mapping(start))
