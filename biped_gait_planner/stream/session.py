"""
The walk session: what is streamed, what waits, and the state a new plan continues from.

A ~/plan request is planned from the streamed state: from rest before the first walk, as a
takeover at the next step boundary while walking, from the standing pose after a walk (or
after its last swing, when walking on from there is infeasible), or from where ``~/stop``
froze it. A plan may wait for ``~/start`` (``stream.autostart`` false) or for its boundary;
a newer request replaces a walk that has not started. Every method that changes the state runs
under :attr:`WalkSession.lock` (the services' threads); the streaming thread only calls
:meth:`WalkSession.on_switch`.
"""

import contextlib
from dataclasses import dataclass
import math
import threading
import time
from typing import NamedTuple, Optional, Sequence

import numpy as np

from .goals import (check_facing, lateral_change, plan_arguments, RequestError, standing_pose,
                    takeover_start)
from .streamer import HEAD_SAMPLES, Segment
from ..bag.convert import JointStateTemplate, OdometryTemplate
from ..core.errors import ParameterError, PlanningError
from ..core.params import GaitParams, MAX_REQUEST_STEPS, MAX_STEPS, Stream
from ..core.pelvis import hip_columns, pelvis_odometry
from ..core.planner import plan_walk
from ..core.timegrid import (first_index_at_or_after, grid_offset_ns, last_index_at_or_before,
                             odom_every)
from ..core.walk import CARTESIAN_CHANNELS, WalkPlan

#: A takeover starts at least this long after planning (the prefetch has its samples by then).
LEAD_S = 0.15
#: A walk from rest (or resumed) starts this long after it is planned; the first one later.
START_LEAD_S = 0.05
FIRST_LEAD_S = 0.5
HIP_X = CARTESIAN_CHANNELS.index('hip_x')


#: A new walk is refused while more plan announcements and bag openings (two per walk), or
#: more bags to close, than this are waiting (the memory of up to 8 walks).
MAX_BACKLOG = 16
#: A walk of more than LONG_WALK_STEPS steps is planned only when at most LONG_WALK_BACKLOG
#: announcements and bags are waiting (hundreds of steps: tenths of a second to plan in the
#: worker, a second for its trajectory message).
LONG_WALK_STEPS = 100
LONG_WALK_BACKLOG = 2
#: Requests waiting for the backlog, or for a plan in progress, beyond this many are refused
#: busy at once (the executor's other threads stay free for ~/stop and the parameters).
MAX_PLAN_WAITERS = 10
#: While the node is busy, up to MAX_PLAN_WAITERS requests wait this long before refusal.
ADMIT_WAIT_S = 2.0


class BusyError(RequestError):
    """A request refused because the node is busy (try again)."""


# Anything the planner raises is a refused request, never the end of the node: the core's own
# errors name the rule; others (e.g. a singular spline system) are reported with their type.
PLAN_ERRORS = (RequestError, ParameterError, PlanningError, ArithmeticError, ValueError,
               np.linalg.LinAlgError, IndexError, KeyError, TypeError)


def plan_error_text(exc) -> str:
    """Return why a plan was refused, as the log and the answers say it."""
    if isinstance(exc, (RequestError, ParameterError, PlanningError)):
        return str(exc)
    return (f'the planner failed ({type(exc).__name__}: {exc}) with these parameters; '
            'the previous plan is kept')


class Templates(NamedTuple):
    """How a walk's samples become the bytes of the streamed topics (a Segment's templates)."""

    setpoints: JointStateTemplate
    joints: JointStateTemplate
    odom: OdometryTemplate
    odom_every: int           # ~/odom is sample k when k % odom_every == 0
    hip_columns: tuple        # hip_x, hip_y (None), hip_z, hip_pitch in the walk's channels

    def odom_at(self, k: int, stamp_ns: int, position: Sequence[float],
                velocity: Sequence[float]) -> Optional[bytes]:
        """Return the ~/odom bytes of sample ``k`` (a row), or None if it is not an odom one."""
        if k % self.odom_every:
            return None
        return self.odom.pack(stamp_ns, *pelvis_odometry(position, velocity, self.hip_columns))


def make_templates(stream: Stream, plan: WalkPlan) -> Templates:
    """
    Return the templates of the streamed topics of ``plan`` with ``stream`` parameters.

    The names are the plan's: nine channels and six joints for a sagittal walk, twelve
    and twelve for a 3D one (``walk.lateral``); the joints carry their efforts. ``~/odom``
    (``stream.frame_id`` -> ``pelvis``) is every :func:`odom_every`-th sample of the stream.
    """
    channels = tuple(plan.channels)
    return Templates(JointStateTemplate(stream.frame_id, channels),
                     JointStateTemplate(stream.frame_id, plan.joint_names, effort=True),
                     OdometryTemplate(stream.frame_id, 'pelvis'),
                     odom_every(stream.rate_hz, stream.odom_rate_hz), hip_columns(channels))


@dataclass
class WalkInfo:
    """What the session knows of one planned walk (a Segment's ``info``)."""

    walk: int
    kind: str                 # fresh, takeover or standing
    start_x_m: float
    goal_x_m: float           # None: walk.num_steps steps
    frame_id: str
    record: bool
    params: GaitParams
    offset_ns: int = None     # its start after the walk it continues (None: from rest)
    continuity_of: tuple = None   # (old plan, takeover time) until the figures are made
    continuity: dict = None   # the jumps at its takeover (made by the finisher)
    discarded: str = None     # why it was never streamed
    goal_y_m: float = None    # a 3D walk's goal y when it side-steps (None: it keeps its y)
    goal_yaw_rad: float = 0.0   # the heading a 3D walk turns to at its goal
    strides: list = None      # a velocity walk's commands (vx, vy, wz) a step (None: a goal)


class WalkSession:
    """
    The walk state machine of the node.

    Parameters
    ----------
    streamer : Streamer
        The streaming thread.
    recording : Recording
        The walks' bags.
    finisher : Finisher
        Runs what follows an answer (a log line costs about 1 ms: they wait too).
    announce : callable
        ``announce(segment, log)``: publish the plan topics of a walk that streams (the node's).
    logger
        Has ``info``, ``warning`` and ``error``.
    planner : callable, optional
        ``planner(params, **request)`` plans a walk as :func:`plan_walk` does (default: that
        function; the node passes :meth:`~.planning.PlanWorker.plan`).

    """

    def __init__(self, streamer, recording, finisher, announce, logger, planner=None):
        self.streamer = streamer
        self._plan_walk = planner or plan_walk
        self.recording = recording
        self._finisher = finisher
        self._announce = announce
        self._logger = logger
        self.lock = threading.RLock()
        self._walks = 0
        self._stopped = None          # (segment, next_k) after ~/stop
        self._queued = None           # a plan waiting for ~/start (autostart false)
        self._last_plan_s = 0.0
        # Requests that wait in admit() for the backlog, and for a plan in progress.
        self._admit_waiters = threading.BoundedSemaphore(MAX_PLAN_WAITERS)
        self._waiters = threading.BoundedSemaphore(MAX_PLAN_WAITERS)
        self._switched = None         # the segment of the last takeover
        # (frame_id, channels, joints, odom_every) -> Templates
        self._templates = {}

    # -- the state (any thread) ------------------------------------------------------------
    def state(self):
        """Return (base segment, next_k, pending, running): what a new plan continues."""
        active, next_k, pending, running = self.streamer.position()
        if not running and self._stopped is not None:
            return self._stopped[0], self._stopped[1], None, False
        if not running:
            return None, 0, None, False
        return active, next_k, pending, True

    def on_switch(self, old, new) -> None:
        """Run on the streaming thread at a takeover: the old walk's bag goes to the closer."""
        self._switched = new
        self.recording.retire(old, 'replaced by walk %d' % new.info.walk)

    def continuity(self) -> dict:
        """Return the jumps at the last takeover (empty before one)."""
        seg = self._switched
        return {} if seg is None else self.continuity_for(seg)

    def continuity_for(self, seg) -> dict:
        """Return (and keep) the jumps where ``seg`` takes over; made off the ~/plan answer."""
        values = seg.info.continuity
        if values is None:
            source = seg.info.continuity_of
            values = {} if source is None else _continuity_of(*source, seg.plan)
            values['at_stamp_ns'] = seg.start_ns
            seg.info.continuity = values
            seg.info.continuity_of = None  # the old plan may be freed
        return values

    def estimated_steps(self, request_start_x, goal_x, params) -> int:
        """Return about how many steps a request needs (from the streamed hip x)."""
        if goal_x is None:
            return params.walk.num_steps
        base, next_k, _, _ = self.state()
        # The walk starts at or ahead of the streamed (or stopped) hip.
        x = (request_start_x or 0.0) if base is None else float(base.row(next_k)[0][HIP_X])
        ratio = (goal_x - x) / params.step.length_m
        return int(min(ratio, 10 * MAX_STEPS)) if math.isfinite(ratio) else 10 * MAX_STEPS

    def admit(self, start_x, goal_x, params, max_request_steps) -> None:
        """
        Run on a service thread: refuse at once a request that cannot be planned now.

        While more of earlier walks' topics and bags than MAX_BACKLOG (LONG_WALK_BACKLOG for a
        long walk) are still being written, up to MAX_PLAN_WAITERS requests wait up to
        ADMIT_WAIT_S for them: a client that asks for one plan after another is never refused,
        and a flood is slowed down rather than refused. Beyond that, BusyError (work and memory
        stay bounded). RequestError when the goal surely needs more than
        ``max_request_steps`` steps.
        """
        est = self.estimated_steps(start_x, goal_x, params)
        if goal_x is not None and est > max_request_steps + 2:  # surely too far
            limit = min(max_request_steps, MAX_STEPS)
            which = (f'the maximum {MAX_STEPS}' if est > MAX_STEPS + 2 else
                     f'{MAX_REQUEST_STEPS} = {limit}, the most a request may need')
            raise RequestError(f'goal.pose.position.x = {goal_x!r}: needs about {est:g} steps '
                               f'of step.length_m = {params.step.length_m:g} from the '
                               f'streamed hip x, more than {which}')
        long_walk = est > LONG_WALK_STEPS
        if self._admissible(long_walk):
            return
        if not self._admit_waiters.acquire(blocking=False):
            raise self._busy(long_walk, est, f'{MAX_PLAN_WAITERS} requests wait already')
        try:
            deadline = time.monotonic() + ADMIT_WAIT_S
            while not self._admissible(long_walk):
                if time.monotonic() >= deadline:
                    raise self._busy(long_walk, est, f'waited {ADMIT_WAIT_S:g} s')
                time.sleep(0.005)
        finally:
            self._admit_waiters.release()

    def _admissible(self, long_walk) -> bool:
        """Return whether a request may be planned now (a long walk: little else queued)."""
        limit = LONG_WALK_BACKLOG if long_walk else MAX_BACKLOG
        return self._finisher.backlog <= limit and self.recording.closing_backlog <= limit

    def _busy(self, long_walk, est, why) -> BusyError:
        if long_walk:
            return BusyError(f'busy: a walk of about {est} steps is planned only when at most '
                             f'{LONG_WALK_BACKLOG} plan announcements and bags are being '
                             f'written ({why}); the walk streamed stays; try again')
        return BusyError(f'busy: {self._finisher.backlog} plan announcements and '
                         f'{self.recording.closing_backlog} bags are still being written '
                         f'({why}); the walk streamed stays; try again')

    @contextlib.contextmanager
    def turn(self, wait_s):
        """
        Run on a service thread: hold the session's lock for one plan (a context).

        A request waits at most ``wait_s`` for a plan in progress, and at most
        MAX_PLAN_WAITERS wait at a time (the executor's other threads stay free for ~/stop,
        ~/start and the parameter services); otherwise BusyError.
        """
        if not self._waiters.acquire(blocking=False):
            raise BusyError(f'busy: another ~/plan is being computed and {MAX_PLAN_WAITERS} '
                            'requests wait for it; the walk streamed stays; try again')
        try:
            if not self.lock.acquire(timeout=wait_s):
                raise BusyError(f'busy: another ~/plan is being computed (waited {wait_s:g} '
                                's); the walk streamed stays; try again')
        finally:
            self._waiters.release()
        try:
            yield
        finally:
            self.lock.release()

    def wait_idle(self, timeout_s) -> bool:
        """Wait up to ``timeout_s`` until no plan, plan topics or bag are being computed."""
        deadline = time.monotonic() + timeout_s
        while (self._finisher.backlog or self.recording.closing_backlog
               or not self._finisher.gate.quiet.is_set()):
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.01)
        return True

    # -- planning (under the lock) ---------------------------------------------------------
    def plan(self, request_start_x, goal_x, params, autostart=True, max_steps=None,
             side=(None, None, 0.0, 0.0), strides=None):
        """
        Run on a service thread: plan a walk from the streamed state, stream or hold it.

        ``side``: the request's start y (None: empty), goal y (None: the walk keeps its y),
        goal yaw (the heading a 3D walk turns to at its goal) and start yaw (read from rest
        only: else the robot's own heading is the start's). ``strides``: a velocity walk's
        commands instead of a goal (:mod:`.velocity`). Returns the new Segment.
        Raises RequestError, ParameterError or PlanningError and then changes nothing.
        """
        with self.lock:
            for attempt in range(4):
                base, next_k, pending, running = self.state()
                # A newer request replaces a walk that has not started. It is planned from
                # the walk streamed now, while that one stays scheduled: if this plan fails,
                # nothing has changed; if that one starts meanwhile, None (planned again).
                seg = self._plan_from(base, next_k, running, request_start_x, goal_x, params,
                                      autostart, LEAD_S * (2 ** attempt) + 2.0 * self._last_plan_s,
                                      max_steps, replaces=pending if autostart else None,
                                      side=side, strides=strides, log_start=attempt == 0)
                if seg is not None:
                    return seg
            raise PlanningError('the takeover boundary passed while planning (4 attempts)')

    def _plan_from(self, base, next_k, running, request_start_x, goal_x, params, autostart,
                   lead_s, max_steps, replaces=None, side=(None, None, 0.0, 0.0),
                   strides=None, log_start=True):
        """
        Plan from ``base`` (None: from rest), then stream, schedule or hold the walk.

        ``log_start``: log a request's start that disagrees with the streamed state (once a
        request: not again when a passed boundary makes it plan again).
        """
        t0 = time.monotonic()
        offset_ns, continuity_of = None, None
        lateral = params.walk.lateral
        goal_y, yaw = (side[1], side[2]) if lateral else (None, 0.0)
        if base is None:
            start_x = 0.0 if request_start_x is None else request_start_x
            start = (start_x, side[0] or 0.0, side[3]) if lateral else (start_x, 0.0, 0.0)
            goal_x, side_kw = plan_arguments(start, goal_x, goal_y, yaw, params, max_steps,
                                             strides=strides)
            plan = self._plan_walk(params, start_x_m=start_x, goal_x_m=goal_x, **side_kw)
            kind = 'fresh'
        else:
            if running:
                t_ref = base.time_s(next_k) + lead_s
                t_ref = max(t_ref, (time.time_ns() - base.start_ns) * 1e-9 + lead_s)
            else:
                t_ref = base.time_s(next_k)
            boundary = (base.plan.boundary_state(t_ref)
                        if t_ref < base.plan.duration_s else None)
            across = lateral_change(base.plan, params)
            if boundary is not None and across:
                if not running:
                    raise RequestError(
                        f'{across}: the walk stopped at t = {t_ref:.3f} s cannot be taken over '
                        'by a walk of the other kind (its channels and joints differ); call '
                        '~/start to finish it, or set walk.lateral back')
                # (a warning: rclpy refuses two severities from the finisher's one call site)
                self._finisher.later(
                    self._logger.warning, f'{across}: no takeover across the change (the '
                    'channels and joints differ); the new walk starts from the standing pose')
                boundary = None
            if boundary is not None:
                if strides is None:   # (a velocity walk takes over any heading)
                    boundary = boundary.facing()   # a velocity walk that has turned
                    check_facing(boundary)
                start_x, middle = takeover_start(boundary)
                kind = 'takeover'
                goal_x, side_kw = plan_arguments((start_x, middle, boundary.heading_rad),
                                                 goal_x, goal_y, yaw, params, max_steps,
                                                 takeover=True, strides=strides)
                try:
                    plan = self._plan_walk(params, start=boundary, goal_x_m=goal_x, **side_kw)
                except PlanningError as exc:
                    if boundary.time_s < base.plan.swing_start_s[-1] - 1e-9:
                        raise
                    # The walk's last swing: it is coming to a stop, from which walking on
                    # may not be feasible; the new walk starts when it stands instead.
                    self._logger.info(f'no takeover at the last swing (t = '
                                      f'{boundary.time_s:.3f} s: {exc}); the new walk '
                                      f'starts from the standing pose')
                    boundary = None
                else:
                    # Logged once the start is known: a fallback to standing logs its own.
                    self._log_start_mismatch(request_start_x if log_start else None, start_x,
                                             f'walking (takeover at t = {boundary.time_s:.3f} s)')
                    offset_ns = int(round(boundary.time_s * 1e9))
                    continuity_of = (base.plan, boundary.time_s)
            if boundary is None:
                start = standing_pose(base) if lateral else (standing_pose(base)[0], 0.0, 0.0)
                start_x = start[0]
                kind = 'standing'
                self._log_start_mismatch(request_start_x if log_start else None, start_x,
                                         'standing')
                goal_x, side_kw = plan_arguments(start, goal_x, goal_y, yaw, params, max_steps,
                                                 strides=strides)
                plan = self._plan_walk(params, start_x_m=start_x, goal_x_m=goal_x, **side_kw)
                if running:
                    end_offset = max(int(round(base.plan.duration_s * 1e9)),
                                     time.time_ns() + int(lead_s * 1e9) - base.start_ns)
                    k0 = first_index_at_or_after(end_offset, base.rate)
                    offset_ns = grid_offset_ns(k0, base.rate)
        if plan.infeasibility is not None:
            # walk.allow_infeasible: planned as asked, but the robot cannot execute it
            self._logger.warning(f'walk.allow_infeasible: streaming an infeasible walk: '
                                 f'{plan.infeasibility}')
        # Only what the stream and the answer need is done here; the other plan messages, the
        # bag and the continuity figures are made by the finisher thread (see announce).
        # A takeover starts LEAD_S or more from now: the prefetch thread has its first samples
        # ready by then. A walk from rest starts sooner: it gets its first samples now.
        seg = Segment(plan, params.stream.rate_hz, prefetch=False,
                      head_samples=HEAD_SAMPLES if kind != 'takeover' else 0)
        self._walks += 1
        seg.templates = self._templates_for(params.stream, plan)
        # Recorded up to record.tail_s after the walk stands: its last sample at or before.
        tail_end_ns = int(round(plan.duration_s * 1e9)) + int(round(params.record.tail_s * 1e9))
        seg.record_last_index = int(last_index_at_or_before(tail_end_ns, seg.rate))
        seg.info = WalkInfo(walk=self._walks, kind=kind, start_x_m=start_x, goal_x_m=goal_x,
                            frame_id=params.stream.frame_id, record=params.record.enabled,
                            params=params, offset_ns=offset_ns, continuity_of=continuity_of,
                            goal_y_m=side_kw.get('goal_y_m'),
                            goal_yaw_rad=side_kw.get('goal_yaw_rad', 0.0),
                            strides=side_kw.get('strides'))
        self._last_plan_s = time.monotonic() - t0
        if not autostart:
            self._queued = seg
            self._logger.info(f'walk {self._walks} planned ({kind}, {plan.num_steps} '
                              'steps); call ~/start to stream it')
            return seg
        if base is None or not running:
            if self._stopped is not None and seg.info.offset_ns is not None:
                return self._resume(seg)
            self._play_fresh(seg)
            return seg
        seg.start_ns = base.start_ns + seg.info.offset_ns
        self.recording.open_bag(seg)
        if not self.streamer.schedule(seg, replaces=replaces):
            self._discard(seg, 'takeover boundary passed while planning'
                          if self.streamer.position().pending is replaces else
                          'the walk it was to replace started while planning')
            return None
        if replaces is not None:
            self.recording.discard(replaces, 'replaced before it started')
        self._announce(seg, True)
        return seg

    def _discard(self, seg, reason):
        """Drop a walk just planned that will not stream (its number is given again)."""
        self.recording.discard(seg, reason)
        self._walks -= 1

    def _log_start_mismatch(self, request_start_x, state_x, state):
        if request_start_x is not None and abs(request_start_x - state_x) > 1e-3:
            self._finisher.later(
                self._logger.warning, f'start.pose.position.x = {request_start_x:.6g} disagrees '
                f'with the streamed state ({state}, hip x = {state_x:.6g}); planning from the '
                'streamed state')

    def _templates_for(self, stream: Stream, plan: WalkPlan) -> Templates:
        """Return the (cached) :func:`make_templates` of ``plan`` with ``stream`` parameters."""
        key = (stream.frame_id, tuple(plan.channels), tuple(plan.joint_names),
               odom_every(stream.rate_hz, stream.odom_rate_hz))
        found = self._templates.get(key)
        if found is None:
            found = self._templates[key] = make_templates(stream, plan)
        return found

    def _play_fresh(self, seg):
        lead = FIRST_LEAD_S if self.streamer.stats.published == 0 else START_LEAD_S
        seg.start_ns = time.time_ns() + int(lead * 1e9)
        self._stopped = None
        self.recording.open_bag(seg)
        self.streamer.play(seg, 0)
        self._announce(seg, True)

    def _resume(self, seg=None):
        """Resume the stopped walk where it stopped (new time origin, new bag)."""
        base, k = self._stopped
        base.start_ns = time.time_ns() + int(START_LEAD_S * 1e9) - grid_offset_ns(k, base.rate)
        self._stopped = None
        self.recording.open_bag(base, k)
        if seg is not None and seg.info.offset_ns is not None:
            seg.start_ns = base.start_ns + seg.info.offset_ns
            self.recording.open_bag(seg)
            self.streamer.play(base, k)
            self.streamer.schedule(seg)
            self._announce(seg, True)
            return seg
        self.streamer.play(base, k)
        self._announce(base, False)
        return base

    # -- ~/start and ~/stop (under the lock) -------------------------------------------------
    def start(self):
        """Run on a service thread: stream the held plan, or resume; return (ok, message)."""
        _, _, _, running = self.streamer.position()
        queued, self._queued = self._queued, None
        if queued is not None:
            if running:
                try:
                    seg = self.plan(None, queued.info.goal_x_m, queued.info.params,
                                    autostart=True, side=(None, queued.info.goal_y_m,
                                                          queued.info.goal_yaw_rad, 0.0))
                except PLAN_ERRORS as exc:
                    self._queued = queued  # still held: ~/start again, or a new ~/plan
                    return False, ('cannot start the planned walk (it stays held): '
                                   f'{plan_error_text(exc)}')
                return True, (f'walk {seg.info.walk} takes over at the next step boundary '
                              f'(stamp {seg.start_ns})')
            if self._stopped is not None and queued.info.offset_ns is not None:
                seg = self._resume(queued)
                return True, (f'resumed the stopped walk; walk {seg.info.walk} takes over '
                              'at its next step boundary')
            self._stopped = None
            self._play_fresh(queued)
            return True, (f'streaming walk {queued.info.walk} ({queued.plan.num_steps} '
                          f'steps) from stamp {queued.start_ns}')
        if running:
            return True, 'already streaming'
        if self._stopped is not None:
            seg = self._resume()
            return True, (f'resumed walk {seg.info.walk} at sample '
                          f'{self.streamer.position().next_k}')
        return False, 'nothing to stream: call ~/plan first'

    def stop(self):
        """Run on a service thread: freeze the stream and close the bag; (ok, message)."""
        self._queued = None
        _, _, _, running = self.streamer.position()
        active, next_k, pending = self.streamer.stop()
        if not running or active is None:
            return True, 'not streaming (nothing to stop)'
        if pending is not None:
            self._discard(pending, 'stream stopped before the takeover')
        self._stopped = (active, next_k)
        self.recording.retire(active, 'stopped')
        t = active.time_s(next_k)
        phase = 'walking' if next_k <= active.last_walk_index else 'standing'
        return True, (f'stopped walk {active.info.walk} ({phase}) at t = '
                      f'{min(t, active.plan.duration_s):.3f} s; last stamp '
                      f'{active.stamp_ns(next_k - 1) if next_k else "-"}; '
                      f'{self.streamer.stats.published} samples published')


def _continuity_of(old_plan, t_s, new_plan):
    """Return the jumps between ``old_plan`` at ``t_s`` and ``new_plan`` at 0."""
    a = old_plan.sample(np.array([t_s]))
    b = new_plan.sample(np.array([0.0]))
    return {
        'position_jump': float(np.max(np.abs(a.position - b.position))),
        'velocity_jump': float(np.max(np.abs(a.velocity - b.velocity))),
        'acceleration_jump': float(np.max(np.abs(a.acceleration - b.acceleration))),
        'joint_position_jump': float(np.max(np.abs(a.joint_position - b.joint_position))),
        'joint_velocity_jump': float(np.max(np.abs(a.joint_velocity - b.joint_velocity))),
        'takeover_time_s': float(t_s),
    }
