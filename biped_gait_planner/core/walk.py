"""
The product of the planner: a planned walk, ready to sample (SPEC 6-7).

:class:`WalkPlan` holds the feet and the hip over the whole walk as piecewise polynomials and
samples them at any times: the nine Cartesian channels (:data:`CARTESIAN_CHANNELS`), the six
joints (:data:`~.legs.JOINT_NAMES`) and the ZMP, as :class:`Samples`; its stability figures
and summary are computed on first use. :class:`BoundaryState` is the state of a running walk
at a step boundary, where a new plan takes over. :func:`~.planner.plan_walk` builds plans.
"""

from dataclasses import dataclass, fields, replace
import math
import threading
from typing import Any, Sequence

import numpy as np
from scipy.interpolate import PPoly

from . import interpolation as ip
from .boundary import BoundaryState
from .efforts import joint_efforts
from .foot import Pivot, pivot_state
from .frame import to_world, to_world_xy
from .lateral import channels_3d, lateral_margins, lateral_samples, support_3d, TIME_DIGITS
from .legs import JOINT_NAMES, leg_ik_derivatives
from .legs3d import JOINT_NAMES_3D
from .params import GaitParams
from .phases import StepTimes
from .stability import (contact_intervals, contact_points, foot_rolls, Stability, stability,
                        support, zmp_x)

CARTESIAN_CHANNELS = ('left_ankle_x', 'left_ankle_z', 'left_foot_pitch', 'right_ankle_x',
                      'right_ankle_z', 'right_foot_pitch', 'hip_x', 'hip_z', 'hip_pitch')
#: The first release's names of the Cartesian foot pitch (the ankle joint's name since SPEC 15).
LEGACY_CHANNEL_NAMES = {'left_ankle_pitch': 'left_foot_pitch',
                        'right_ankle_pitch': 'right_foot_pitch'}
FEET = ('left', 'right')
#: Sampling interval of the whole-walk checks (reach, stability), phase boundaries added.
WALK_CHECK_INTERVAL_S = 0.005
#: Names of the paths of :meth:`WalkPlan.paths`: (name, position column, lateral offset sign).
PATHS = (('hip', 6, 0.0), ('left_ankle', 0, 1.0), ('right_ankle', 3, -1.0))
#: :meth:`WalkPlan.sample` takes at most this many times at once (16 s at 1 kHz): the whole
#: body's intermediate arrays stay in the cache (100 steps at 1 kHz, 91 551 samples, in 0.33 s
#: against 0.53 s at once).
SAMPLE_BLOCK = 16384


@dataclass(frozen=True)
class Samples:
    """
    Sampled walk: rows are times, columns the plan's ``channels`` and ``joint_names``.

    A sagittal walk's are CARTESIAN_CHANNELS and JOINT_NAMES; a 3D walk's (``walk.lateral``)
    the twelve of :func:`~.lateral.channels_3d` and JOINT_NAMES_3D, and ``zmp_y_m``.
    """

    t_s: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    joint_position: np.ndarray
    joint_velocity: np.ndarray
    joint_acceleration: np.ndarray
    zmp_x_m: np.ndarray
    zmp_y_m: np.ndarray | None = None
    #: Each joint's feedforward torque (n, joints) (N m; :mod:`.efforts`).
    joint_effort: np.ndarray | None = None

    @classmethod
    def concatenate(cls, parts: Sequence['Samples']) -> 'Samples':
        """Return the samples of ``parts`` one after the other (rows in their order)."""
        def joined(name: str) -> Any:
            arrays = [getattr(p, name) for p in parts]
            return None if arrays[0] is None else np.concatenate(arrays)
        return cls(**{f.name: joined(f.name) for f in fields(cls)})


@dataclass(frozen=True)
class FootTrack:
    """
    One foot over the whole walk: its ankle x, z and pitch, and its pivot intervals.

    ``pivots`` holds a row (t0, t1, cx, cz, rx, rz, p_ref) per interval in which the ankle
    turns about a contact point (:meth:`pivot_row`); the PPolys hold a stand-in there.
    """

    x: PPoly
    z: PPoly
    pitch: PPoly
    pivots: np.ndarray

    @classmethod
    def from_pieces(cls, pieces, pivots) -> 'FootTrack':
        """
        Join consecutive pieces into one track.

        Parameters
        ----------
        pieces : sequence of tuple
            (x, z, pitch) PPolys of consecutive time intervals.
        pivots : sequence of tuple
            The pivot rows of the pieces (:meth:`pivot_row`).

        Returns
        -------
        FootTrack
            The foot over the union of the intervals.

        """
        return cls(x=ip.concatenate([p[0] for p in pieces]),
                   z=ip.concatenate([p[1] for p in pieces]),
                   pitch=ip.concatenate([p[2] for p in pieces]),
                   pivots=np.array(pivots, dtype=float).reshape(-1, 7))

    @staticmethod
    def pivot_row(t0, t1, pivot: Pivot, dx_m=0.0) -> tuple:
        """
        Return the pivot row of ``pivot`` on [t0, t1], moved forward by ``dx_m``.

        Parameters
        ----------
        t0, t1 : float
            The walk times the pivot starts and ends at.
        pivot : Pivot
            The contact point and the ankle's reference pose about it.
        dx_m : float
            How far the pivot moves forward (the arm does not change).

        Returns
        -------
        tuple
            (t0, t1, cx, cz, rx, rz, p_ref): the centre, the arm to the reference ankle and
            the reference pitch.

        """
        return (t0, t1, pivot.center_x_m + dx_m, pivot.center_z_m,
                pivot.ankle_ref_x_m - pivot.center_x_m, pivot.ankle_ref_z_m - pivot.center_z_m,
                pivot.pitch_ref_rad)


class WalkPlan:
    """
    A planned walk: sample it at any times (seconds from the walk start).

    Built by :func:`~.planner.plan_walk`; immutable once built.
    """

    def __init__(self, *, params: GaitParams, request: dict, footholds: Sequence[Any],
                 swing_feet: Sequence[int], tracks: Sequence[FootTrack],
                 hip: Sequence[PPoly], duration_s: float, num_steps: int, ground: Any,
                 check_report: dict, initial_margin_m: float | None = None,
                 lateral: Any = None, lead_s: float = 0.0) -> None:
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
        #: The lateral tracks of a 3D walk (a :class:`~.lateral.LateralTracks`; None: sagittal).
        self.lateral = lateral
        #: How long the walk stands before its first swing (s): a walk from rest leads in
        #: (:data:`~.lateral.LEAD_IN_S`, :func:`~.assembly.assemble`), a takeover does not.
        self.lead_s = float(lead_s)
        if lateral is not None:
            y = lateral.merged()
            self._lateral_pp = (y, y.derivative(1), y.derivative(2))
        self.contact_report = check_report
        #: The longest hip-ankle distance of either leg on the check grid (set by the planner's
        #: reach check, which refuses a walk that reaches thigh + shank).
        self.max_reach_m: float | None = None
        self._initial_margin_m = initial_margin_m
        #: Why the robot could not execute the walk (None: feasible; set by the planner's
        #: feasibility check, which refuses such a walk unless walk.allow_infeasible).
        self.infeasibility: str | None = None
        #: The figures of that check (a :class:`~.planner.Feasibility`).
        self.feasibility: Any = None
        self._check_samples: Samples | None = None
        self._stability: Stability | None = None
        self._summary: dict | None = None
        self._lazy_lock = threading.Lock()
        #: The walk's frame (:mod:`.frame`): its start heading; what it shows is turned by it.
        self.heading_rad = 0.0
        #: A velocity walk's limits that cut its commands (names, :mod:`.strides`).
        self.limited: tuple = ()

    def __getstate__(self):
        """Return the plan's state to pickle (a plan crosses from a planning process)."""
        state = self.__dict__.copy()
        del state['_lazy_lock']
        return state

    def __setstate__(self, state):
        """Restore a pickled plan."""
        self.__dict__.update(state)
        self._lazy_lock = threading.Lock()

    # -- figures (computed on first use: a plan is ready to stream before them) ----------
    def check_times_s(self) -> np.ndarray:
        """Return the times of the whole-walk checks: every 5 ms and every phase boundary."""
        t = self.step_times
        starts = self.swing_start_s
        phases = np.concatenate([starts + dt for dt in t.contact_changes_s[:-1]]
                                + [self.inherited_flat_s(), [self.duration_s]])
        return np.union1d(np.arange(0.0, self.duration_s, WALK_CHECK_INTERVAL_S), phases)

    @property
    def min_margin_m(self) -> float | None:
        """Return the walk's smallest exact ZMP margin, x and y (None before its check)."""
        return getattr(getattr(self, 'feasibility', None), 'min_margin_m', None)

    def inherited_flat_s(self) -> list:
        """Return when the front foot inherited at a takeover is flat, if not at a phase."""
        flat = (self.request.get('start') or {}).get('front_flat_s')
        return [] if flat is None else [float(flat)]

    def _figures(self):
        with self._lazy_lock:
            if self._summary is None:
                checks, self._check_samples = self._check_samples, None
                if checks is None:
                    checks = self.sample(self.check_times_s(), efforts=False, local=True)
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
        assert self._stability is not None   # (set by _figures)
        return self._stability

    @property
    def summary(self) -> dict:
        """Return the summary of the walk: duration, steps, margins, maxima."""
        if self._summary is None:
            self._figures()
        assert self._summary is not None   # (set by _figures)
        return self._summary

    @property
    def channels(self) -> tuple:
        """Return the Cartesian channels of the samples' columns (12 in 3D, else 9)."""
        return CARTESIAN_CHANNELS if self.lateral is None else channels_3d(CARTESIAN_CHANNELS)

    @property
    def joint_names(self) -> tuple:
        """Return the joints of the samples' joint columns (JOINT_NAMES_3D in 3D)."""
        return JOINT_NAMES if self.lateral is None else JOINT_NAMES_3D

    # -- timing -------------------------------------------------------------------------
    @property
    def num_swings(self) -> int:
        """Return the number of swings (num_steps + 1 for a walk from rest)."""
        return len(self.swing_feet)

    @property
    def swing_start_s(self) -> np.ndarray:
        """Return the start time of every swing."""
        starts = self.step_times.start_s(np.arange(self.num_swings))
        if not self.lead_s:
            return starts
        return np.round(starts + self.lead_s, TIME_DIGITS)  # as the delayed tracks

    @property
    def start_x_m(self) -> float:
        """Return where the hip starts (x, in the world)."""
        return self._hip_xy(0.0)[0]

    @property
    def goal_x_m(self) -> float:
        """Return where the hip ends (feet side by side under it; x, in the world)."""
        return self._hip_xy(self.duration_s)[0]

    def _hip_xy(self, t_s: float) -> tuple:
        """Return the hip's world (x, y) at ``t_s`` (y 0 for a sagittal walk)."""
        y = 0.0 if self.lateral is None else float(self.lateral.hip_y(t_s))
        return tuple(float(v) for v in to_world_xy(self.heading_rad, self._hip[0](t_s), y))

    # -- sampling -----------------------------------------------------------------------
    def sample_cartesian(self, t_s, local: bool = False):
        """
        Return position, velocity, acceleration (n, channels) of :attr:`channels` at ``t_s``.

        Times are clamped to [0, duration]; after the end the robot stands still. ``local``:
        in the walk's frame (:attr:`heading_rad`), not turned into the world.
        """
        t_in = np.atleast_1d(np.asarray(t_s, dtype=float))
        t = np.clip(t_in, 0.0, self.duration_s)
        pos, vel, acc = self._pivoting(t, (self._merged(t), self._d1(t), self._d2(t)))
        if self.lateral is not None:
            pos, vel, acc = (np.hstack([a, pp(t)]) for a, pp in zip((pos, vel, acc),
                                                                    self._lateral_pp))
        after = t_in > self.duration_s
        vel[after] = 0.0
        acc[after] = 0.0
        if self.heading_rad and not local:
            return tuple(to_world(self.heading_rad, v, order == 0)
                         for order, v in enumerate((pos, vel, acc)))
        return pos, vel, acc

    def positions(self, t_s, local: bool = False) -> np.ndarray:
        """
        Return the Cartesian positions, shape (n, channels), at ``t_s`` (clamped to the walk).

        The position part of :meth:`sample_cartesian`, at a third of its cost.
        """
        t = np.clip(np.atleast_1d(np.asarray(t_s, dtype=float)), 0.0, self.duration_s)
        pos = self._pivoting(t, (self._merged(t),))[0]
        pos = pos if self.lateral is None else np.hstack([pos, self._lateral_pp[0](t)])
        return to_world(self.heading_rad, pos, True) if self.heading_rad and not local else pos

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

    def sample(self, t_s, efforts: bool = True, local: bool = False) -> Samples:
        """
        Sample every channel, joint and the ZMP at ``t_s`` (clamped to [0, duration]).

        ``efforts``: the joints' feedforward torques too (the planner's checks need none);
        ``local``: in the walk's frame (joints and efforts are the same in both). More than
        :data:`SAMPLE_BLOCK` times are sampled a block at a time, each sample as alone.
        """
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        if len(t) <= SAMPLE_BLOCK:
            return self._sample_block(t, efforts, local)
        return Samples.concatenate([self._sample_block(t[i:i + SAMPLE_BLOCK], efforts, local)
                                    for i in range(0, len(t), SAMPLE_BLOCK)])

    def _sample_block(self, t: np.ndarray, efforts: bool, local: bool) -> Samples:
        """Return :meth:`sample` at the times ``t`` (one block)."""
        pos, vel, acc = self.sample_cartesian(t, local=True)
        if self.lateral is not None:
            points = contact_points(self, t, pos)
            s = lateral_samples(self, t, pos, vel, acc, points, support_3d(self, points, pos),
                                Samples, efforts)
            if not self.heading_rad or local:
                return s
            zmp = to_world_xy(self.heading_rad, s.zmp_x_m, s.zmp_y_m)
            return replace(s, position=to_world(self.heading_rad, pos, True),
                           velocity=to_world(self.heading_rad, vel, False),
                           acceleration=to_world(self.heading_rad, acc, False),
                           zmp_x_m=zmp[0], zmp_y_m=zmp[1])
        states = leg_states(self.params, pos, vel, acc)
        joints = [np.empty((len(t), 6)) for _ in range(3)]
        for foot, state in enumerate(states):
            for j, joint in enumerate((state.hip, state.knee, state.ankle)):
                for order in range(3):
                    joints[order][:, 3 * foot + j] = joint[order]
        points = contact_points(self, t, pos)
        zmp = zmp_x(self.params, pos, acc, states, support(points))
        return Samples(t_s=t, position=pos, velocity=vel, acceleration=acc,
                       joint_position=joints[0], joint_velocity=joints[1],
                       joint_acceleration=joints[2], zmp_x_m=zmp,
                       joint_effort=joint_efforts(self, t, (pos, vel, acc), joints, points)
                       if efforts else None)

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
        if self.lead_s:
            times = np.round(times, TIME_DIGITS)   # the delayed tracks' times
        return np.unique(times[(times > 1e-9) & (times < self.duration_s - 1e-9)])

    def jumps(self, t_s, eps_s: float = 1e-8) -> dict:
        """Return each sampled quantity's largest change across ``t_s +- eps_s`` (a jump)."""
        t = np.asarray(t_s, dtype=float)
        a, b = self.sample(t - eps_s), self.sample(t + eps_s)
        return {name: float(np.abs(getattr(a, name) - getattr(b, name)).max(initial=0.0))
                for name in ('position', 'velocity', 'acceleration', 'joint_position',
                             'joint_velocity', 'joint_acceleration')}

    def contacts(self, t_s):
        """Return, per foot, arrays (lo, hi) of the contact interval in x (NaN: in the air)."""
        s = self.sample(t_s, efforts=False, local=True)
        return contact_intervals(self, s)

    def paths(self, max_poses: int = 2000, interval_s: float = 0.05, names=None) -> dict:
        """
        Return the hip and ankle paths: name -> (t (n,), xyz (n, 3), pitch (n,), yaw (n,)).

        Poses every ``interval_s``, spaced wider on long walks to keep at most ``max_poses``.
        ``names`` picks some of ``hip``, ``left_ankle``, ``right_ankle`` (default: all).
        """
        known = [name for name, _, _ in PATHS]
        if names is not None and not set(names) <= set(known):
            raise ValueError(f'names = {names!r}: must be some of {known}')
        n = min(int(self.duration_s / interval_s) + 1, max_poses)
        t = np.linspace(0.0, self.duration_s, max(n, 2))
        pos, half, out = self.positions(t), 0.5 * self.params.leg.hip_width_m, {}
        for name, col, side in PATHS:   # y and yaw: columns 9-11 and 12-14 (3D), else 0
            k = 9 + ('left_ankle', 'right_ankle', 'hip').index(name)
            y, yaw = ((np.full(len(t), side * half), np.zeros(len(t))) if self.lateral is None
                      else (pos[:, k], pos[:, k + 3]))
            if names is None or name in names:
                out[name] = (t, np.column_stack([pos[:, col], y, pos[:, col + 1]]),
                             pos[:, col + 2], yaw)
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
        phases = self.step_times
        tail = phases.double_support_end_s
        assert phases.foot_flat_s is not None   # (set by StepTimes)
        flat = phases.foot_flat_s - phases.period_s   # the heel strike's end after t_b
        track = self._tracks[front]

        def cut(pp):
            return ip.shifted(ip.restrict(pp, t_b, t_b + tail), -t_b)

        pivot = None
        rows = track.pivots
        hit = np.nonzero((rows[:, 0] <= t_b + 1e-12) & (rows[:, 1] >= t_b + flat - 1e-12))[0]
        heel = foot_rolls(self, s - 1)[1]   # (the swing that landed the front foot)
        if len(hit) and heel:
            r = rows[hit[0]]
            pivot = Pivot(r[2], r[3], r[2] + r[4], r[3] + r[5], r[6])
        state = self.sample_cartesian(np.array([t_b]), local=True)
        hip_x = tuple(float(v[0, 6]) for v in state)
        hip_z = tuple(float(v[0, 7]) for v in state)
        hip_y = None if self.lateral is None else tuple(float(v[0, 11]) for v in state)
        return BoundaryState(
            time_s=t_b, rear_foot=FEET[rear], rear=self.footholds[s], front=self.footholds[s + 1],
            hip_x=hip_x, hip_z=hip_z, front_x=cut(track.x), front_z=cut(track.z),
            front_pitch=cut(track.pitch), front_pivot=pivot, origin_x_m=self.ground.origin_x_m,
            front_index=self._foothold_index(s + 1), hip_y=hip_y,
            front_flat_s=flat if phases.heel_off_s else None, heading_rad=self.heading_rad,
            front_rolls=heel)

    def with_hip_x(self, hip_x: PPoly) -> 'WalkPlan':
        """
        Return this walk with another hip x (same feet, hip z and pitch).

        Parameters
        ----------
        hip_x : scipy.interpolate.PPoly
            The hip x on [0, duration_s].

        Returns
        -------
        WalkPlan
            A new plan; the planner's checks (reach, feasibility) are not carried over.

        """
        return WalkPlan(params=self.params, request=self.request, footholds=self.footholds,
                        swing_feet=self.swing_feet, tracks=self._tracks,
                        hip=(hip_x, self._hip[1], self._hip[2]), duration_s=self.duration_s,
                        num_steps=self.num_steps, ground=self.ground,
                        check_report=self.contact_report,
                        initial_margin_m=self._initial_margin_m, lateral=self.lateral,
                        lead_s=self.lead_s)

    def with_lateral(self, lateral) -> 'WalkPlan':
        """Return this walk with other lateral tracks (None: the sagittal walk)."""
        return WalkPlan(params=self.params, request=self.request, footholds=self.footholds,
                        swing_feet=self.swing_feet, tracks=self._tracks, hip=self._hip,
                        duration_s=self.duration_s, num_steps=self.num_steps,
                        ground=self.ground, check_report=self.contact_report,
                        initial_margin_m=self._initial_margin_m, lateral=lateral,
                        lead_s=self.lead_s)

    def _foothold_index(self, j):
        start = self.request.get('start')
        base = 0 if start is None else int(start['front_index']) - 1
        return base + j - 1 if j >= 1 else 0


# -- helpers -----------------------------------------------------------------------------
def leg_states(params, pos, vel, acc):
    """
    Return the :class:`~.legs.LegState` of the left and right leg for Cartesian samples.

    Parameters
    ----------
    params : GaitParams
        The parameters (the leg lengths).
    pos, vel, acc : numpy.ndarray
        (n, 9) positions, velocities and accelerations in :data:`CARTESIAN_CHANNELS` order.

    Returns
    -------
    list of LegState
        The left and the right leg: hip, knee and ankle angles with two derivatives.

    """
    leg = params.leg
    return [leg_ik_derivatives(
        (pos[:, 6], vel[:, 6], acc[:, 6]), (pos[:, 7], vel[:, 7], acc[:, 7]),
        (pos[:, col], vel[:, col], acc[:, col]),
        (pos[:, col + 1], vel[:, col + 1], acc[:, col + 1]),
        (pos[:, col + 2], vel[:, col + 2], acc[:, col + 2]),
        leg.thigh_length_m, leg.shank_length_m) for col in (0, 3)]


def _summary(plan, s) -> dict:
    st = plan.stability
    summary = {
        'duration_s': plan.duration_s, 'num_steps': plan.num_steps,
        'num_swings': plan.num_swings, 'start_x_m': plan.start_x_m,
        'goal_x_m': plan.goal_x_m,
        'margin_m': st.margin_m, 'double_support_margin_m': st.double_support_margin_m,
        'min_margin_m': plan.min_margin_m,
        'feasible': plan.infeasibility is None, 'infeasibility': plan.infeasibility,
        'liftoff_offset_m': st.liftoff_offset_m, 'touchdown_offset_m': st.touchdown_offset_m,
        'max_sink_m': plan.contact_report['max_sink_m'],
        'max_slip_m': plan.contact_report['max_slip_m'],
    }
    if plan.lateral is not None:
        summary.update(lateral_margins(plan, s))
    for i, name in enumerate(plan.channels):
        summary[f'max_abs_{name}_vel'] = float(np.abs(s.velocity[:, i]).max())
        summary[f'max_abs_{name}_acc'] = float(np.abs(s.acceleration[:, i]).max())
    for i, name in enumerate(plan.joint_names):
        summary[f'max_abs_{name}_vel'] = float(np.abs(s.joint_velocity[:, i]).max())
    return summary
