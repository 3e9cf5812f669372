"""
The ``gait_planner`` node: parameters, the plan service, fixed-rate streams and bags.

The node only wires and converts; planning is the core's (:func:`plan_walk`). Threads:

- the executor threads (``rclpy.spin``) run the services, the parameter callback and the 1 Hz
  diagnostics timer; ``~/plan`` plans, answers and hands a :class:`Segment` to
- the streaming thread (:class:`Streamer`), which packs and publishes one sample per absolute
  deadline and passes the same bytes to the bag recorder (non-blocking);
- the streamer's prefetch thread computes the segment's samples in chunks, ahead of the stream;
- the plan finisher, after the ~/plan answer is sent: the paths and trajectory topics, opening
  the bag, the takeover's continuity figures and deferred log lines;
- a closer thread, which closes a walk's bag off the stream's path: ``record.tail_s`` after the
  walk reaches its final pose (one bag per walk; the standing pose streams on unrecorded), or
  when the walk is replaced or stopped.
"""

import gc
import json
import math
import os
import queue
import shutil
import signal
import sys
import tempfile
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Path
from nav_msgs.srv import GetPlan
import numpy as np
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.exceptions import ParameterNotDeclaredException
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory
import yaml

from . import diagnostics
from .command_line import help_text, init_error_text, params_file_error, wants_help
from .convert import path_msg, pelvis_transform, plan_paths, status_msg, trajectory_msg
from .parameters import declare_all, node_values, parameter_value
from .replay import qos_profile
from .streamer import HEAD_SAMPLES, Segment, Streamer
from .. import threadnames
from ..bag.convert import JointStateTemplate
from ..bag.keys import KEY_PARAMS, KEY_RATE, KEY_REQUEST, KEY_SUMMARY, KEY_WALK, KEY_WALK_START
from ..bag.recorder import BagRecorder, QosSpec, RecordError
from ..core.errors import ParameterError, PlanningError
from ..core.legs import JOINT_NAMES
from ..core.params import (GaitParams, MAX_BAG_BYTES, MAX_REQUEST_STEPS, MAX_STEPS, NODE_NAME,
                           NODE_ONLY, REALTIME_PRIORITY, SPEC_BY_NAME)
from ..core.timegrid import first_index_at_or_after, grid_offset_ns, last_index_at_or_before
from ..core.walk import CARTESIAN_CHANNELS, plan_walk

LEAD_S = 0.15
START_LEAD_S = 0.05
FIRST_LEAD_S = 0.5
TF_RATE_HZ = 50.0  # odom -> pelvis, for RViz (the setpoint topics carry every sample)
SETPOINT_DEPTH = 1000  # one second at 1 kHz: a late burst is not lost by a reliable reader
GIL_SWITCH_INTERVAL_S = 0.0005
PLAN_WAIT_S = 0.15
# The ~/plan answer has one hip pose per this much walk time (~/hip_path: one per 0.05 s):
# a Python client spends about 40 us converting each pose it receives.
RESPONSE_INTERVAL_S = 0.1
TRIM_INTERVAL_S = 2.0
# How long a long walk waits for earlier plan topics and bags to be done before it is refused.
LONG_WALK_WAIT_S = 0.3
STOP_WAIT_S = 0.8
EXECUTOR_THREADS = 10
MAX_BACKLOG = 4
LONG_WALK_STEPS = 100
HIP_X = CARTESIAN_CHANNELS.index('hip_x')
HIP_POSE = tuple(CARTESIAN_CHANNELS.index(c) for c in ('hip_x', 'hip_z', 'hip_pitch'))


class StartupError(RuntimeError):
    """The node cannot start (unwritable bag folder, invalid parameters)."""


class UndeclaredParameterError(ParameterNotDeclaredException):
    """An update names a parameter the node does not have; str() is ``name = value: rule``."""

    def __init__(self, parameters):
        super().__init__([p.name for p in parameters])
        self.text = '; '.join(f'{p.name} = {parameter_value(p)!r}: not a parameter of '
                              f'{NODE_NAME} (undeclared)' for p in parameters)

    def __str__(self):
        """Return the names, values and the rule."""
        return self.text


class RequestError(ValueError):
    """A plan request that cannot be planned (the message names field or rule)."""


def _finite_pose(pose_stamped):
    p, o = pose_stamped.pose.position, pose_stamped.pose.orientation
    return all(math.isfinite(v) for v in (p.x, p.y, p.z, o.x, o.y, o.z, o.w))


def _is_empty(pose_stamped) -> bool:
    """Return True for a pose left as constructed: no frame, position zero (any rotation)."""
    p = pose_stamped.pose.position
    return pose_stamped.header.frame_id == '' and not any((p.x, p.y, p.z))


class GaitPlannerNode(Node):
    """Plan walks on request and stream them at a fixed rate (SPEC 11)."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        declare_all(self)
        try:
            self._params = GaitParams.from_mapping(node_values(self))
        except ParameterError as exc:
            raise StartupError(str(exc)) from None
        self.add_pre_set_parameters_callback(self._coerce_updates)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._realtime_priority = int(self.get_parameter(REALTIME_PRIORITY).value)
        self._max_bag_bytes = int(self.get_parameter(MAX_BAG_BYTES).value) or None
        self._max_request_steps = int(self.get_parameter(MAX_REQUEST_STEPS).value)
        # Read-only, fixed now: stored in every bag with the others.
        self._node_only_values = {name: self.get_parameter(name).value for name in NODE_ONLY}
        self._record_dir = os.path.abspath(os.path.expanduser(self._params.record.directory))
        self._check_record_directory()
        sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)

        self._topics = {}  # name -> (topic, type, QosSpec): what is published and recorded
        publisher = self._publisher
        self._pub_setpoints = publisher('setpoints', JointState, SETPOINT_DEPTH)
        self._pub_joints = publisher('joint_setpoints', JointState, SETPOINT_DEPTH)
        self._pub_paths = {name: publisher(name, Path, 1, transient=True)
                           for name in ('hip_path', 'left_ankle_path', 'right_ankle_path')}
        self._pub_trajectory = publisher('trajectory', JointTrajectory, 1, transient=True)
        self._pub_diagnostics = publisher('diagnostics', DiagnosticArray, 10,
                                          topic='/diagnostics')
        self._setpoints_topic = self._pub_setpoints.topic_name
        self._joints_topic = self._pub_joints.topic_name
        self._templates = {}          # frame_id -> (setpoints, joint_setpoints) templates

        self._lock = threading.RLock()
        self._walks = 0
        self._stopped = None          # (segment, next_k) after ~/stop
        self._queued = None           # a plan waiting for ~/start (autostart false)
        self._last_plan_s = 0.0
        self._switched = None         # the segment of the last takeover
        self._recording_status = 'idle'
        self._bags = []               # paths of the bags written by this node
        self._record_errors = 0
        self._dropped = 0
        self._closing = queue.SimpleQueue()
        self._retire_lock = threading.Lock()
        self._closer = threading.Thread(target=self._close_loop, name=threadnames.CLOSER,
                                        daemon=True)
        self._closer.start()
        self._publish_lock = threading.Lock()
        # Set while no ~/plan answer is being computed or sent: the plan finisher and the
        # streamer's prefetch wait for it, so they do not take the GIL from the answer.
        self._quiet = threading.Event()
        self._quiet.set()
        self._answer_lock = threading.Lock()
        self._answer_local = threading.local()
        self._answering = 0
        self._announce_seq = 0
        self._finisher = queue.SimpleQueue()
        self._finisher_thread = threading.Thread(target=self._finish_loop,
                                                 name=threadnames.FINISHER, daemon=True)
        self._finisher_thread.start()
        self._streamer = Streamer(self._emit, self._realtime_priority,
                                  on_switch=self._on_switch, logger=self.get_logger(),
                                  prefetch_gate=self._quiet)
        self._streamer.start()
        self._streamer.shield()  # the other threads cannot hold the GIL while preempted
        self._destroyed = False
        self._busy_refusals = 0
        self._last_refusal = ''
        self._done_walk = None     # the last walk whose end was logged
        self._refusals = 0
        #: Which counters grew within the recent window (the diagnostics timer's own).
        self._recent = {'recording': diagnostics.Recent(), 'refusal': diagnostics.Recent()}
        self._last_trim = 0.0
        self._backlog = 0          # finisher tasks queued or running
        self._closing_backlog = 0  # bags waiting to be closed

        # With the MultiThreadedExecutor of main(), requests wait for a plan in progress at most
        # PLAN_WAIT_S, and parameter services and diagnostics never wait for planning.
        plan_service = self.create_service(GetPlan, '~/plan', self._on_plan,
                                           callback_group=ReentrantCallbackGroup())
        self._release_after_send(plan_service)
        triggers = ReentrantCallbackGroup()
        self.create_service(Trigger, '~/start', self._on_start, callback_group=triggers)
        self.create_service(Trigger, '~/stop', self._on_stop, callback_group=triggers)
        self.create_timer(1.0, self._publish_diagnostics)
        self._start_tf()

        if self._params.walk.plan_on_startup:
            try:
                self._plan(0.0, None, self._params, autostart=self._params.stream.autostart)
            except PLAN_ERRORS as exc:
                self.get_logger().error(f'start-up plan failed: {_plan_error_text(exc)}')
        bags = (f'recording each walk to {self._record_dir}' if self._params.record.enabled
                else 'not recording (record.enabled false)')
        self.get_logger().info(
            f'gait_planner ready: streaming at {self._params.stream.rate_hz:g} Hz on '
            f'{self._pub_setpoints.topic_name} and {self._pub_joints.topic_name} (frame '
            f'{self._params.stream.frame_id!r}, realtime {self._streamer.rt_status}); {bags}; '
            'plan with the service ~/plan; Ctrl-C to stop')

    def _publisher(self, name, msg_type, depth, transient=False, topic=None):
        """Create a reliable publisher of ``~/name`` and note it for the bags."""
        qos = QosSpec(reliability='reliable', history_depth=depth,
                      durability='transient_local' if transient else 'volatile')
        pub = self.create_publisher(msg_type, topic or f'~/{name}', qos_profile(qos))
        type_name = '/'.join(msg_type.__module__.split('.')[:2] + [msg_type.__name__])
        self._topics[name] = (pub.topic_name, type_name, qos)
        return pub

    # ------------------------------------------------------------------ parameters
    @staticmethod
    def _coerce_updates(params):
        """Pre-set callback: an integer given for a float parameter is that float (as in -p)."""
        out = []
        for p in params:
            spec = SPEC_BY_NAME.get(p.name)
            if spec is not None and spec.kind == 'float' and p.type_ == Parameter.Type.INTEGER:
                p = Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
            elif (spec is not None and spec.kind == 'float_list'
                  and p.type_ == Parameter.Type.INTEGER_ARRAY):
                p = Parameter(p.name, Parameter.Type.DOUBLE_ARRAY, [float(v) for v in p.value])
            out.append(p)
        return out

    def _check_undeclared_parameters(self, parameter_list):
        """Refuse undeclared names with a reason that names them (rclpy 7.1 lists none)."""
        names = [p for p in parameter_list
                 if isinstance(p, Parameter) and p.name not in self._parameters]
        if names and not self._allow_undeclared_parameters:
            raise UndeclaredParameterError(names)
        return super()._check_undeclared_parameters(parameter_list)

    def _apply_descriptor(self, parameter, descriptor=None, check_read_only=True):
        """Check a value against its descriptor; a refusal says ``name = value: rule``."""
        result = super()._apply_descriptor(parameter, descriptor, check_read_only)
        if not result.successful and getattr(self, '_params', None) is not None:
            result.reason = self._descriptor_reason(parameter, result.reason)
        return result

    def _descriptor_reason(self, parameter, reason):
        name = parameter.name
        value = parameter_value(parameter)
        spec = SPEC_BY_NAME.get(name)
        if name in NODE_ONLY or (spec is not None and spec.read_only):
            if 'read-only' in reason or 'read only' in reason:
                return f'{name} = {value!r}: read-only (fixed when the node starts)'
        if spec is not None:
            candidate = node_values(self)
            candidate[name] = value
            try:
                GaitParams.from_mapping(candidate)
            except ParameterError as exc:
                if exc.name == name:
                    return str(exc)
        return f'{name} = {value!r}: {reason}'

    def _on_set_parameters(self, params):
        updates = {p.name: parameter_value(p) for p in params if p.name not in NODE_ONLY}
        if not updates:
            return SetParametersResult(successful=True)
        candidate = node_values(self)
        candidate.update(updates)
        try:
            new = GaitParams.from_mapping(candidate)
        except ParameterError as exc:
            reason = str(exc)
            if exc.name not in updates:
                # A cross-parameter rule broke on another parameter: name the update first.
                changed = ', '.join(f'{k} = {v!r}' for k, v in updates.items())
                reason = f'{changed}: breaks the rule {reason}'
            self.get_logger().warning(f'parameter update rejected: {reason}')
            return SetParametersResult(successful=False, reason=reason)
        self._params = new  # read once per request: no lock (a plan may hold it for long)
        self.get_logger().info('parameters updated (apply to the next plan): '
                               + ', '.join(f'{k} = {v!r}' for k, v in updates.items()))
        return SetParametersResult(successful=True)

    def _check_record_directory(self):
        if not self._params.record.enabled:
            return
        try:
            os.makedirs(self._record_dir, exist_ok=True)
            with tempfile.NamedTemporaryFile(dir=self._record_dir, prefix='.probe'):
                pass
        except OSError as exc:
            raise StartupError(
                f'record.directory = {self._params.record.directory!r}: cannot be written '
                f'({exc.strerror or exc}); choose a writable folder or set '
                'record.enabled:=false') from None

    # ------------------------------------------------------------------ streaming
    def _emit(self, segment, k, stamp_ns):
        pos, vel, jpos, jvel = segment.row(k)
        cart_template, joint_template = segment.templates
        # Serialised here (about 1 us each), published as such and recorded as the same bytes.
        cart = cart_template.pack(stamp_ns, pos, vel)
        joints = joint_template.pack(stamp_ns, jpos, jvel)
        rec = segment.recorder
        if rec is not None and k > segment.record_last_index:
            # record.tail_s after the final pose: the closer closes the bag (off this thread);
            # the stream goes on unrecorded until the next walk.
            self._retire(segment, 'walk done')
            rec = None
        # Each message is recorded right after it was published (and only then).
        self._pub_setpoints.publish(cart)
        if rec is not None:
            rec.write(self._setpoints_topic, stamp_ns, cart)
        self._pub_joints.publish(joints)
        if rec is not None:
            rec.write(self._joints_topic, stamp_ns, joints)

    def _templates_for(self, frame_id):
        """Return the JointState templates of the two setpoint topics in ``frame_id``."""
        pair = self._templates.get(frame_id)
        if pair is None:
            pair = self._templates[frame_id] = (JointStateTemplate(frame_id, CARTESIAN_CHANNELS),
                                                JointStateTemplate(frame_id, JOINT_NAMES))
        return pair

    def _on_switch(self, old, new):
        """Run in the streaming thread at a takeover: hand the old bag to the closer."""
        self._switched = new
        self._retire(old, 'replaced by walk %d' % new.info['walk'])

    def _retire(self, segment, reason):
        # The stream (tail or takeover) and ~/stop may retire a walk at once: one closes it.
        with self._retire_lock:
            rec, segment.recorder = segment.recorder, None
        if rec is not None:
            self._closing_backlog += 1
            self._closing.put((rec, segment, reason, False))

    def _close_loop(self):
        threadnames.name_os_thread()
        while True:
            item = self._closing.get()
            if item is None:
                return
            rec, segment, reason, remove = item
            try:
                if remove:
                    _close_and_remove(rec, reason)
                else:
                    self._close_recorder(rec, segment, reason)
            except Exception as exc:  # noqa: B902 - report and go on
                self.get_logger().error(f'bag closer: {exc!r}')
            finally:
                self._closing_backlog -= 1

    def _close_recorder(self, rec, segment, reason):
        summary = dict(segment.plan.summary)
        summary.update({'walk': segment.info['walk'], 'ended': reason})
        if isinstance(rec, _PendingBag) and not rec.wait_open():
            return  # never opened: reported when opening failed
        try:
            info = rec.close(summary=summary)
        except Exception as exc:  # noqa: B902 - report and go on
            self._record_errors += 1
            self.get_logger().error(f'closing bag of walk {segment.info["walk"]}: {exc}')
            return
        dropped = int(getattr(info, 'dropped', 0) or 0)
        self._dropped += dropped
        error = getattr(info, 'error', None)
        if error:
            self._recording_status = f'error: walk {segment.info["walk"]}: {error}'
        else:
            self._recording_status = f'closed walk {segment.info["walk"]} ({reason})'
        self.get_logger().info(
            f'bag of walk {segment.info["walk"]} closed ({reason}): {getattr(info, "path", "?")}'
            f' {getattr(info, "message_counts", "?")}, dropped {dropped}')

    # ------------------------------------------------------------------ planning
    def _state(self):
        """Return (base segment, next_k, pending, running) of the stream."""
        active, next_k, pending, running = self._streamer.position()
        if not running and self._stopped is not None:
            return self._stopped[0], self._stopped[1], None, False
        if not running:
            return None, 0, None, False
        return active, next_k, pending, True

    def _plan(self, request_start_x, goal_x, params, autostart=True, max_steps=None):
        """
        Plan a walk from the streamed state (or ``request_start_x``) and stream or queue it.

        Returns the new Segment. Raises RequestError, ParameterError or PlanningError and
        then changes nothing.
        """
        with self._lock:
            for attempt in range(4):
                base, next_k, pending, running = self._state()
                # A newer request replaces a walk that has not started. It is planned from
                # the walk streamed now, while that one stays scheduled: if this plan fails,
                # nothing has changed; if that one starts meanwhile, None (planned again).
                seg = self._plan_from(base, next_k, running, request_start_x, goal_x, params,
                                      autostart, LEAD_S * (2 ** attempt) + 2.0 * self._last_plan_s,
                                      max_steps, replaces=pending if autostart else None)
                if seg is not None:
                    return seg
            raise PlanningError('the takeover boundary passed while planning (4 attempts)')

    def _plan_from(self, base, next_k, running, request_start_x, goal_x, params, autostart,
                   lead_s, max_steps, replaces=None):
        t0 = time.monotonic()
        rate_hz = params.stream.rate_hz
        origin = {}
        if base is None:
            start_x = 0.0 if request_start_x is None else request_start_x
            goal_x = self._check_goal(start_x, goal_x, params, max_steps)
            plan = plan_walk(params, start_x_m=start_x, goal_x_m=goal_x)
            kind = 'fresh'
        else:
            if running:
                t_ref = base.time_s(next_k) + lead_s
                t_ref = max(t_ref, (time.time_ns() - base.start_ns) * 1e-9 + lead_s)
            else:
                t_ref = base.time_s(next_k)
            boundary = (base.plan.boundary_state(t_ref)
                        if t_ref < base.plan.duration_s else None)
            if boundary is not None:
                start_x = float(boundary.hip_x[0])
                kind = 'takeover'
                self._log_start_mismatch(request_start_x, start_x,
                                         f'walking (takeover at t = {boundary.time_s:.3f} s)')
                goal_x = self._check_goal(start_x, goal_x, params, max_steps)
                try:
                    plan = plan_walk(params, start=boundary, goal_x_m=goal_x)
                except PlanningError as exc:
                    if boundary.time_s < base.plan.swing_start_s[-1] - 1e-9:
                        raise
                    # The walk's last swing: it is coming to a stop, from which walking on
                    # may not be feasible; the new walk starts when it stands instead.
                    self.get_logger().info(f'no takeover at the last swing (t = '
                                           f'{boundary.time_s:.3f} s: {exc}); the new walk '
                                           f'starts from the standing pose')
                    boundary = None
                else:
                    origin['offset_ns'] = int(round(boundary.time_s * 1e9))
                    origin['continuity_of'] = (base.plan, boundary.time_s)
            if boundary is None:
                start_x = float(base.final_row[0][HIP_X])
                kind = 'standing'
                self._log_start_mismatch(request_start_x, start_x, 'standing')
                goal_x = self._check_goal(start_x, goal_x, params, max_steps)
                plan = plan_walk(params, start_x_m=start_x, goal_x_m=goal_x)
                if running:
                    end_offset = max(int(round(base.plan.duration_s * 1e9)),
                                     time.time_ns() + int(lead_s * 1e9) - base.start_ns)
                    k0 = first_index_at_or_after(end_offset, base.rate)
                    origin['offset_ns'] = grid_offset_ns(k0, base.rate)
        if plan.infeasibility is not None:
            # walk.allow_infeasible: planned as asked, but the robot cannot execute it
            self.get_logger().warning(f'walk.allow_infeasible: streaming an infeasible walk: '
                                      f'{plan.infeasibility}')
        # Only what the stream and the answer need is done here; the other plan messages, the
        # bag and the continuity figures are made by the finisher thread (see _announce).
        # A takeover starts LEAD_S or more from now: the prefetch thread has its first samples
        # ready by then. A walk from rest starts sooner: it gets its first samples now.
        seg = Segment(plan, rate_hz, prefetch=False,
                      head_samples=HEAD_SAMPLES if kind != 'takeover' else 0)
        self._walks += 1
        seg.templates = self._templates_for(params.stream.frame_id)
        # Recorded up to record.tail_s after the walk stands: its last sample at or before.
        tail_end_ns = int(round(plan.duration_s * 1e9)) + int(round(params.record.tail_s * 1e9))
        seg.record_last_index = int(last_index_at_or_before(tail_end_ns, seg.rate))
        seg.info = {'walk': self._walks, 'kind': kind, 'start_x_m': start_x,
                    'goal_x_m': goal_x, 'frame_id': params.stream.frame_id,
                    'record': params.record.enabled, 'params': params,
                    'continuity_of': origin.get('continuity_of'),
                    'offset_ns': origin.get('offset_ns')}
        self._last_plan_s = time.monotonic() - t0
        if not autostart:
            self._queued = seg
            self.get_logger().info(f'walk {self._walks} planned ({kind}, {plan.num_steps} '
                                   'steps); call ~/start to stream it')
            return seg
        if base is None or not running:
            if self._stopped is not None and seg.info['offset_ns'] is not None:
                return self._resume(seg)
            self._play_fresh(seg)
            return seg
        seg.start_ns = base.start_ns + seg.info['offset_ns']
        self._open_bag(seg)
        if not self._streamer.schedule(seg, replaces=replaces):
            self._discard(seg, 'takeover boundary passed while planning'
                          if self._streamer.position()[2] is replaces else
                          'the walk it was to replace started while planning')
            self._walks -= 1
            return None
        if replaces is not None:
            self._discard(replaces, 'replaced before it started')
        self._announce(seg)
        return seg

    def _estimated_steps(self, request_start_x, goal_x, params):
        """Return about how many steps a request needs (from the streamed hip x)."""
        if goal_x is None:
            return params.walk.num_steps
        base, next_k, _, _ = self._state()
        # The walk starts at or ahead of the streamed (or stopped) hip.
        x = (request_start_x or 0.0) if base is None else float(base.row(next_k)[0][HIP_X])
        ratio = (goal_x - x) / params.step.length_m
        return int(min(ratio, 10 * MAX_STEPS)) if math.isfinite(ratio) else 10 * MAX_STEPS

    def _check_goal(self, start_x, goal_x, params, max_steps=None):
        limit = MAX_STEPS if max_steps is None else min(max_steps, MAX_STEPS)
        if goal_x is None or abs(goal_x - start_x) <= 1e-9:
            if params.walk.num_steps > limit:
                raise RequestError(
                    f'walk.num_steps = {params.walk.num_steps}: a request may need at most '
                    f'{MAX_REQUEST_STEPS} = {limit} steps (planning more would hold the '
                    'answer for seconds)')
            return None
        if goal_x < start_x - 1e-9:
            raise RequestError(f'goal.pose.position.x = {goal_x!r}: is behind the start '
                               f'x = {start_x:.6g} (walks go forward along +x)')
        ratio = (goal_x - start_x) / params.step.length_m
        steps = math.ceil(ratio - 1e-9) if math.isfinite(ratio) else math.inf
        if steps > limit:
            which = (f'the maximum {MAX_STEPS}' if steps > MAX_STEPS else
                     f'{MAX_REQUEST_STEPS} = {limit}, the most a request may need')
            raise RequestError(f'goal.pose.position.x = {goal_x!r}: needs {steps:g} steps of '
                               f'step.length_m = {params.step.length_m:g} from x = '
                               f'{start_x:.6g}, more than {which}')
        return goal_x

    def _log_start_mismatch(self, request_start_x, state_x, state):
        if request_start_x is not None and abs(request_start_x - state_x) > 1e-3:
            self._log_later(
                f'start.pose.position.x = {request_start_x:.6g} disagrees with the streamed '
                f'state ({state}, hip x = {state_x:.6g}); planning from the streamed state')

    def _continuity(self):
        """Return the jumps at the last takeover."""
        seg = self._switched
        return {} if seg is None else self._continuity_for(seg)

    def _continuity_for(self, seg):
        """Return (and keep) the jumps where ``seg`` takes over; made off the ~/plan answer."""
        values = seg.info.get('continuity')
        if values is None:
            source = seg.info.get('continuity_of')
            values = {} if source is None else self._continuity_of(*source, seg.plan)
            values['at_stamp_ns'] = seg.start_ns
            seg.info['continuity'] = values
            seg.info['continuity_of'] = None  # the old plan may be freed
        return values

    @staticmethod
    def _continuity_of(old_plan, t_s, new_plan):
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

    def _play_fresh(self, seg):
        lead = FIRST_LEAD_S if self._streamer.stats.published == 0 else START_LEAD_S
        seg.start_ns = time.time_ns() + int(lead * 1e9)
        self._stopped = None
        self._open_bag(seg)
        self._streamer.play(seg, 0)
        self._announce(seg)

    def _resume(self, seg=None):
        """Resume the stopped walk where it stopped (new time origin, new bag)."""
        base, k = self._stopped
        base.start_ns = time.time_ns() + int(START_LEAD_S * 1e9) - grid_offset_ns(k, base.rate)
        self._stopped = None
        self._open_bag(base, k)
        if seg is not None and seg.info['offset_ns'] is not None:
            seg.start_ns = base.start_ns + seg.info['offset_ns']
            self._open_bag(seg)
            self._streamer.play(base, k)
            self._streamer.schedule(seg)
            self._announce(seg)
            return seg
        self._streamer.play(base, k)
        self._announce(base, log=False)
        return base

    def _announce(self, seg, log=True):
        """
        Publish (and record) the plan topics of a streamed walk, from the finisher thread.

        ``~/plan`` answers first; the paths, the trajectory, the bag's copies and the
        continuity figures follow (tens of milliseconds for a few steps).  Topics of a walk
        that a newer walk was announced after are recorded but not published: the latched
        topics always end with the newest plan.
        """
        with self._publish_lock:
            self._announce_seq += 1
            seq = self._announce_seq
        self._finish(self._finish_announce, seg, seg.start_ns, log, seq)

    def _defer_to_answer(self, limit_s=1.0):
        """Let a ~/plan answer in progress go first (the GIL is shared), at most ``limit_s``."""
        self._quiet.wait(limit_s)

    def _answer_begins(self):
        """Mark this thread's ~/plan answer as a planned one: others wait until it is sent."""
        if getattr(self._answer_local, 'holding', False):
            return
        self._answer_local.holding = True
        with self._answer_lock:
            self._answering += 1
            self._quiet.clear()

    def _answer_ends(self):
        """End this thread's planned answer, if it has one (refusals never began one)."""
        if not getattr(self._answer_local, 'holding', False):
            return
        self._answer_local.holding = False
        with self._answer_lock:
            self._answering -= 1
            if not self._answering:
                self._quiet.set()

    def _release_after_send(self, service):
        """
        End a ~/plan answer once its response is sent, not when the callback returns.

        The executor serialises and sends the returned response after the callback; the
        finisher and the prefetch wait until then (rclpy has no hook for it, so the service's
        ``send_response`` is wrapped).
        """
        send = service.send_response

        def send_response(response, header):
            try:
                send(response, header)
            finally:
                self._answer_ends()
        service.send_response = send_response

    def _finish(self, func, *args):
        self._backlog += 1
        self._finisher.put((func, args, True))

    def _log_later(self, text):
        """Log a warning from the finisher, after the answer (a line costs ~1 ms: /rosout)."""
        self._finisher.put((self.get_logger().warning, (text,), False))

    def _finish_loop(self):
        threadnames.name_os_thread()
        while True:
            item = self._finisher.get()
            if item is None:
                return
            func, args, counted = item
            self._defer_to_answer()
            try:
                func(*args)
            except Exception as exc:  # noqa: B902 - report and go on
                self.get_logger().error(f'plan finisher: {exc!r}')
            finally:
                if counted:
                    self._backlog -= 1

    def _finish_announce(self, seg, start_ns, log, seq):
        if seg.info.get('discarded'):
            return
        t0 = time.monotonic()
        frame = seg.info['frame_id']
        msgs = plan_paths(seg.plan, frame, start_ns)
        self._defer_to_answer()
        msgs['trajectory'] = trajectory_msg(seg.plan, frame, start_ns)
        self._defer_to_answer()
        self._continuity_for(seg)
        self._publish_plan_topics(seg, msgs, seq)
        plan = seg.plan
        if log:
            st = plan.stability
            self.get_logger().info(
                f'walk {seg.info["walk"]} ({seg.info["kind"]}): {plan.num_steps} steps, '
                f'{plan.duration_s:.3f} s from x = {seg.info["start_x_m"]:.4g} to '
                f'{plan.footholds[-1].x_m:.4g} m, ZMP margin {st.margin_m * 1e3:.1f} mm '
                f'(double support {st.double_support_margin_m * 1e3:.1f} mm), first sample at '
                f'{_clock_text(start_ns)} (stamp {start_ns}) at {seg.rate_hz:g} Hz (plan topics '
                f'done {time.monotonic() - t0:.3f} s later)')

    @staticmethod
    def _response_path(seg, stamp_ns):
        """Return the hip path of the ~/plan answer (one pose per RESPONSE_INTERVAL_S)."""
        points, pitch = seg.plan.paths(interval_s=RESPONSE_INTERVAL_S, names=('hip',))['hip'][-2:]
        return path_msg(points, pitch, seg.info['frame_id'], stamp_ns)

    def _publish_plan_topics(self, seg, msgs, seq):
        """Publish the plan topics (unless a newer walk was announced) and record them."""
        with self._publish_lock:
            if seq == self._announce_seq:
                for name, msg in msgs.items():
                    pub = self._pub_trajectory if name == 'trajectory' else self._pub_paths[name]
                    try:
                        pub.publish(msg)
                    except Exception as exc:  # noqa: B902 - e.g. shutting down: still record
                        self.get_logger().warning(f'cannot publish {name}: {exc}')
        rec = seg.recorder
        if rec is not None:
            now = time.time_ns()
            for name, msg in msgs.items():
                rec.write(self._topics[name][0], now, msg)

    def _open_bag(self, seg, first_k=0):
        """
        Give ``seg`` a bag: a stand-in now (it keeps every message), the real one soon.

        No bag (``seg.recorder`` None) when recording is off, or when the walk streams from
        sample ``first_k`` on and that is past its ``record.tail_s`` (a stopped walk resumed
        while it stands).
        """
        seg.recorder = None
        if not seg.info['record'] or first_k > seg.record_last_index:
            return
        slot = _PendingBag()
        seg.recorder = slot
        self._finish(self._finish_open_bag, seg, slot, seg.start_ns)

    def _finish_open_bag(self, seg, slot, start_ns):
        if slot.cancelled or seg.info.get('discarded'):
            slot.cancel()
            return
        walk = seg.info['walk']
        try:
            rec = BagRecorder(self._record_dir, storage=seg.info['params'].record.storage,
                              custom_data=self._custom_data(seg, start_ns),
                              max_bag_bytes=self._max_bag_bytes, prefix=NODE_NAME, walk=walk,
                              on_error=lambda err: self._on_record_error(walk, err))
            for topic, msgtype, qos in self._topics.values():
                rec.add_topic(topic, msgtype, qos)
        except Exception as exc:  # noqa: B902 - whatever failed, the slot must not wait for it
            self._record_errors += 1
            self._recording_status = f'error: {exc}'
            self.get_logger().error(f'cannot record walk {walk}: {exc}; streaming goes on')
            slot.fail()
            return
        if not slot.attach(rec):  # discarded meanwhile
            _close_and_remove(rec)
            return
        path = getattr(rec, 'path', None)
        if path is not None:
            self._bags.append(str(path))
            self.get_logger().info(f'walk {walk}: recording to {path}')
        self._recording_status = f'recording walk {walk}' + (f' to {path}' if path else '')

    def _on_record_error(self, walk, err):
        """Run in a bag writer thread when recording stops early (disk full, size limit)."""
        self._record_errors += 1
        self._recording_status = f'error: walk {walk}: {err}'
        self.get_logger().error(f'recording of walk {walk} stopped: {err}; streaming goes on')

    def _custom_data(self, seg, start_ns):
        params = seg.info['params']
        plan = seg.plan
        return {
            KEY_PARAMS: params.to_yaml(extra=self._node_only_values),
            KEY_REQUEST: yaml.safe_dump(plan.request, sort_keys=False),
            KEY_WALK_START: str(start_ns),
            KEY_RATE: repr(seg.rate_hz),
            KEY_SUMMARY: json.dumps(_jsonable(plan.summary)),
            KEY_WALK: str(seg.info['walk']),
        }

    def _discard(self, seg, reason):
        seg.info['discarded'] = reason  # never streamed: the finisher skips it
        rec, seg.recorder = seg.recorder, None
        if isinstance(rec, _PendingBag):
            rec = rec.cancel()  # None: never opened, and now it will not be
        if rec is None:
            return
        path = str(getattr(rec, 'path', ''))
        if path in self._bags:
            self._bags.remove(path)
        # Closing costs tens of milliseconds (metadata YAML): off the service's thread.
        self._closing_backlog += 1
        self._closing.put((rec, seg, reason, True))

    # ------------------------------------------------------------------ services
    def _wait_idle(self, timeout_s):
        """Wait up to ``timeout_s`` until no plan, plan topics or bag are being computed."""
        deadline = time.monotonic() + timeout_s
        while self._backlog or self._closing_backlog or not self._quiet.is_set():
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.01)
        return True

    def _on_plan(self, request, response):
        try:
            return self._answer_plan(request, response)
        except BaseException:
            self._answer_ends()
            raise

    def _answer_plan(self, request, response):
        params = self._params
        frame = params.stream.frame_id
        response.plan = Path()
        response.plan.header.frame_id = frame
        response.plan.header.stamp = self.get_clock().now().to_msg()
        try:
            for label, pose in (('start', request.start), ('goal', request.goal)):
                if pose.header.frame_id not in ('', frame):
                    raise RequestError(f'{label}.header.frame_id = {pose.header.frame_id!r}: '
                                       f'must be stream.frame_id ({frame!r}) or empty')
                if not _finite_pose(pose):
                    raise RequestError(f'{label}.pose = {_pose_text(pose)}: must be finite '
                                       '(no NaN or inf)')
            # An empty start means "from where the robot is" (x = 0 before the first walk).
            start_x = None if _is_empty(request.start) else float(request.start.pose.position.x)
            goal_x = float(request.goal.pose.position.x)
            empty_goal = start_x is None and _is_empty(request.goal)
            goal = None if goal_x == start_x or empty_goal else goal_x
            # Bounded work: while the topics and bags of earlier walks are still being made,
            # a new walk is refused (memory and CPU stay bounded under a flood of requests).
            if self._backlog > MAX_BACKLOG or self._closing_backlog > MAX_BACKLOG:
                self._busy_refusals += 1
                raise RequestError(f'busy: {self._backlog} plan announcements and '
                                   f'{self._closing_backlog} bags are still being written; '
                                   'the walk streamed stays; try again')
            # A long walk (hundreds of steps: tenths of a second to plan, seconds for its
            # trajectory) is only planned when nothing else is being computed.
            est = self._estimated_steps(start_x, goal, params)
            if goal is not None and est > self._max_request_steps + 2:  # surely too far
                limit = min(self._max_request_steps, MAX_STEPS)
                which = (f'the maximum {MAX_STEPS}' if est > MAX_STEPS + 2 else
                         f'{MAX_REQUEST_STEPS} = {limit}, the most a request may need')
                raise RequestError(f'goal.pose.position.x = {goal!r}: needs about {est:g} steps '
                                   f'of step.length_m = {params.step.length_m:g} from the '
                                   f'streamed hip x, more than {which}')
            if est > LONG_WALK_STEPS and not self._wait_idle(LONG_WALK_WAIT_S):
                self._busy_refusals += 1
                raise RequestError(f'busy: a walk of about {est} steps is planned only when no '
                                   'other plan, plan topics or bag are being computed; the walk '
                                   'streamed stays; try again')
            # Bounded answer: a request waits at most PLAN_WAIT_S for a plan in progress.
            if not self._lock.acquire(timeout=PLAN_WAIT_S):
                self._busy_refusals += 1
                raise RequestError(f'busy: another ~/plan is being computed (waited {PLAN_WAIT_S} '
                                   's); the walk streamed stays; try again')
            # Ended by send_response (see _release_after_send): the finisher and the prefetch
            # wait until this answer is sent; a quick refusal holds nobody.
            self._answer_begins()
            try:
                seg = self._plan(start_x, goal, params, autostart=params.stream.autostart,
                                 max_steps=self._max_request_steps)
            finally:
                self._lock.release()
        except PLAN_ERRORS as exc:
            refusal = f'~/plan ({_request_text(request)}) rejected: {_plan_error_text(exc)}'
            self._last_refusal = refusal
            self._refusals += 1
            self.get_logger().warning(refusal)
            return response
        response.plan = self._response_path(
            seg, seg.start_ns if seg.start_ns is not None else time.time_ns())
        return response

    def _trigger(self, response, action, wait_s):
        """Run a Trigger service's ``action`` under the plan lock, or answer busy."""
        if not self._lock.acquire(timeout=wait_s):
            self._busy_refusals += 1
            response.success = False
            response.message = f'busy: a plan is being computed (waited {wait_s} s)'
            return response
        try:
            return action(response)
        finally:
            self._lock.release()

    def _on_start(self, request, response):
        return self._trigger(response, self._start, PLAN_WAIT_S)

    def _start(self, response):
        _, _, _, running = self._streamer.position()
        queued, self._queued = self._queued, None
        if queued is not None:
            if running:
                try:
                    seg = self._plan(None, queued.info['goal_x_m'], queued.info['params'],
                                     autostart=True)
                except PLAN_ERRORS as exc:
                    self._queued = queued  # still held: ~/start again, or a new ~/plan
                    response.success = False
                    response.message = ('cannot start the planned walk (it stays held): '
                                        f'{_plan_error_text(exc)}')
                    return response
                response.message = (f'walk {seg.info["walk"]} takes over at the next step '
                                    f'boundary (stamp {seg.start_ns})')
            elif self._stopped is not None and queued.info['offset_ns'] is not None:
                seg = self._resume(queued)
                response.message = (f'resumed the stopped walk; walk {seg.info["walk"]} '
                                    'takes over at its next step boundary')
            else:
                self._stopped = None
                self._play_fresh(queued)
                response.message = (f'streaming walk {queued.info["walk"]} '
                                    f'({queued.plan.num_steps} steps) from stamp '
                                    f'{queued.start_ns}')
            response.success = True
            return response
        if running:
            response.success = True
            response.message = 'already streaming'
            return response
        if self._stopped is not None:
            seg = self._resume()
            response.success = True
            response.message = (f'resumed walk {seg.info["walk"]} at sample '
                                f'{self._streamer.position()[1]}')
            return response
        response.success = False
        response.message = 'nothing to stream: call ~/plan first'
        return response

    def _on_stop(self, request, response):
        return self._trigger(response, self._stop, STOP_WAIT_S)

    def _stop(self, response):
        self._queued = None
        _, _, _, running = self._streamer.position()
        active, next_k, pending = self._streamer.stop()
        if not running or active is None:
            response.success = True
            response.message = 'not streaming (nothing to stop)'
            return response
        if pending is not None:
            self._discard(pending, 'stream stopped before the takeover')
            self._walks -= 1
        self._stopped = (active, next_k)
        self._retire(active, 'stopped')
        t = active.time_s(next_k)
        phase = 'walking' if next_k <= active.last_walk_index else 'standing'
        response.success = True
        response.message = (f'stopped walk {active.info["walk"]} ({phase}) at t = '
                            f'{min(t, active.plan.duration_s):.3f} s; last stamp '
                            f'{active.stamp_ns(next_k - 1) if next_k else "-"}; '
                            f'{self._streamer.stats.published} samples published')
        return response

    # ------------------------------------------------------------------ diagnostics
    def diagnostics(self) -> dict:
        """Return the node's state as a flat dict (also published on /diagnostics)."""
        active, next_k, pending, running = self._streamer.position()
        rate = active.rate_hz if active is not None else self._params.stream.rate_hz
        recent = int(round(rate * diagnostics.RECENT_WINDOW_S))
        stats = self._streamer.stats.snapshot(recent=recent)
        if not running or active is None:
            state = 'idle'
        elif next_k <= active.last_walk_index:
            state = 'walking'
        else:
            state = 'standing'
        values = {'state': state}
        values.update({
            'samples_published': stats['published'], 'late_samples': stats['late'],
            'skipped_samples': stats['skipped'], 'max_lateness_ms': stats['max_late_ms'],
            'p50_lateness_ms': stats['p50_late_ms'], 'p99_lateness_ms': stats['p99_late_ms'],
            'recent_window_s': diagnostics.RECENT_WINDOW_S,
            'recent_p50_lateness_ms': stats['recent_p50_late_ms'],
            'recent_p99_lateness_ms': stats['recent_p99_late_ms'],
            'recent_max_lateness_ms': stats['recent_max_late_ms'],
            'takeovers': stats['switches'],
            'rate_hz': active.rate_hz if active is not None else self._params.stream.rate_hz,
            'realtime_priority': self._realtime_priority,
            'realtime_status': self._streamer.rt_status,
            'realtime_policy_fifo': self._streamer.policy_is_fifo(),
            'recording': self._recording_status if self._params.record.enabled else 'off',
            'recording_dropped': self._dropped + self._live_dropped(active),
            'recording_errors': self._record_errors,
            'stream_errors': len(self._streamer.errors),
            'plan_busy_refusals': self._busy_refusals,
            'plan_refusals': self._refusals,
            'last_refused_request': self._last_refusal,
            'recent_late_samples': stats['recent_late'],
        })
        if active is not None:
            values['walk'] = active.info['walk']
            values['walk_time_s'] = min(active.time_s(next_k), active.plan.duration_s)
            values['num_steps'] = active.plan.num_steps
            leg = active.plan.params.leg
            values['ik_reach_ratio'] = active.plan.max_reach_m / (leg.thigh_length_m
                                                                  + leg.shank_length_m)
            stab = getattr(active.plan, 'stability', None)
            if stab is not None:
                values['stability_margin_m'] = stab.margin_m
                values['double_support_margin_m'] = stab.double_support_margin_m
            values.update(diagnostics.plan_values(active.plan))
        for key, value in self._continuity().items():
            values[f'continuity_{key}'] = value
        return values

    def _trim_when_idle(self):
        """
        Return freed memory to the system once the work of a burst of requests is done.

        A flood of plans frees tens of MB of messages and samples that glibc would keep: at
        most every TRIM_INTERVAL_S, with nothing planned, announced or closed, it is trimmed.
        """
        now = time.monotonic()
        if now - self._last_trim < TRIM_INTERVAL_S or self._backlog or self._closing_backlog \
                or not self._quiet.is_set():
            return
        self._last_trim = now
        _trim_heap()

    @staticmethod
    def _live_dropped(active):
        rec = getattr(active, 'recorder', None) if active is not None else None
        return int(getattr(rec, 'dropped', 0) or 0) if rec is not None else 0

    def _start_tf(self):
        """Broadcast odom -> pelvis at TF_RATE_HZ when tf2_msgs is installed, else say so."""
        try:
            from tf2_msgs.msg import TFMessage
        except ImportError:
            self.get_logger().info('no TF: tf2_msgs is not installed (a ROS installation has '
                                   'it), so odom -> pelvis is not broadcast; RViz RobotModel '
                                   'needs it, the topics do not')
            return
        self._tf_message = TFMessage
        self._pub_tf = self.create_publisher(TFMessage, '/tf', 10)
        self.create_timer(1.0 / TF_RATE_HZ, self._publish_tf)

    def _publish_tf(self):
        """Run on the executor (timer): the pelvis at the sample streamed last."""
        active, next_k, _, running = self._streamer.position()
        if active is None or not running:
            return
        k = max(next_k - 1, 0)
        position = active.row(k)[0]
        msg = self._tf_message()
        msg.transforms = [pelvis_transform(active.info['frame_id'], active.stamp_ns(k),
                                           *(position[i] for i in HIP_POSE))]
        self._pub_tf.publish(msg)

    def _log_walk_done(self, active, state):
        """Run on the executor (diagnostics timer): say once that a walk reached its end."""
        walk = active.info['walk']
        if state == 'standing' and walk != self._done_walk:
            self._done_walk = walk
            self.get_logger().info(f'walk {walk} done: standing at x = '
                                   f'{active.final_row[0][HIP_X]:.3f} m')

    def _publish_diagnostics(self):
        """Run on the executor (timer): publish and record the status of the recent window."""
        self._trim_when_idle()
        values = self.diagnostics()
        now = time.monotonic()
        recent = {'recording': self._recent['recording'].grew(
                      values['recording_dropped'] + values['recording_errors'], now),
                  'refusal': self._recent['refusal'].grew(values['plan_refusals'], now)}
        problems = diagnostics.stream_problems(
            values, self._realtime_priority > 0 and not self._streamer.rt_applied, recent)
        active = self._streamer.position()[0]
        if active is not None:
            problems += diagnostics.plan_problems(active.plan)
            self._log_walk_done(active, values['state'])
        level, message = diagnostics.summary(values['state'], problems)
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [status_msg('gait_planner: stream', level, message, values)]
        self._pub_diagnostics.publish(msg)
        active = self._streamer.position()[0]
        rec = getattr(active, 'recorder', None)
        if rec is not None:
            rec.write(self._topics['diagnostics'][0], time.time_ns(), msg)

    # ------------------------------------------------------------------ shutdown
    def stop_streaming(self):
        """Stop the streaming thread after the sample it is publishing (idempotent)."""
        self._streamer.shutdown()

    def destroy_node(self):
        """Stop the stream, close every bag, then destroy the node."""
        if not self._destroyed:
            self._destroyed = True
            active, _, pending = self._streamer.stop()
            self._streamer.shutdown()
            self._finisher.put(None)  # open the bags and write the plan topics still queued
            self._finisher_thread.join(30.0)
            self._closing.put(None)
            self._closer.join(10.0)
            for seg, reason in ((active, 'node shut down'), (pending, 'never started')):
                if seg is not None and seg.recorder is not None:
                    rec, seg.recorder = seg.recorder, None
                    self._close_recorder(rec, seg, reason)
        return super().destroy_node()


# Anything the planner raises is a refused request, never the end of the node: the core's own
# errors name the rule; others (e.g. a singular spline system) are reported with their type.
PLAN_ERRORS = (RequestError, ParameterError, PlanningError, ArithmeticError, ValueError,
               np.linalg.LinAlgError, IndexError, KeyError, TypeError)


def _plan_error_text(exc):
    if isinstance(exc, (RequestError, ParameterError, PlanningError)):
        return str(exc)
    return (f'the planner failed ({type(exc).__name__}: {exc}) with these parameters; '
            'the previous plan is kept')


def _pose_text(pose):
    p = pose.pose.position
    return f'({p.x!r}, {p.y!r}, {p.z!r}, ...)'


def _clock_text(stamp_ns):
    """Return a stamp as local clock time, ``17:26:22.302``."""
    return time.strftime('%H:%M:%S', time.localtime(stamp_ns // 1_000_000_000)) + \
        f'.{stamp_ns // 1_000_000 % 1000:03d}'


def _request_text(request):
    """Return a GetPlan request as the log names it: ``start x = 0 (odom), goal x = 5``."""
    def one(label, pose):
        if _is_empty(pose):
            return f'{label} empty'
        frame = f' ({pose.header.frame_id})' if pose.header.frame_id else ''
        return f'{label} x = {pose.pose.position.x:.6g}{frame}'
    return f"{one('start', request.start)}, {one('goal', request.goal)}"


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


def _libc():
    try:
        import ctypes
        return ctypes.CDLL('libc.so.6')
    except OSError:  # not glibc
        return None


_LIBC = _libc()


#: Allocations from this size on are mmapped, and so returned to the system when freed.
MMAP_THRESHOLD_BYTES = 256 * 1024


def _limit_malloc_arenas(count=2):
    """
    Use at most ``count`` glibc malloc arenas: many executor threads would each keep one.

    And a fixed mmap threshold: glibc's own rises after each large free, so that the plans'
    large temporary arrays (the ZMP hip fit's) came from the heap and stayed resident.
    """
    if _LIBC is not None and hasattr(_LIBC, 'mallopt'):
        _LIBC.mallopt(-8, count)  # M_ARENA_MAX
        _LIBC.mallopt(-3, MMAP_THRESHOLD_BYTES)  # M_MMAP_THRESHOLD


def _trim_heap():
    """Give the heap's free memory back to the system (glibc ``malloc_trim``)."""
    if _LIBC is not None and hasattr(_LIBC, 'malloc_trim'):
        _LIBC.malloc_trim(0)


def main(args=None):
    """Run the node until SIGINT or SIGTERM; exit 2 on a start-up error (one line)."""
    argv = sys.argv if args is None else list(args)
    if wants_help(argv):
        sys.stdout.write(help_text())
        return 0
    _limit_malloc_arenas()
    # Own SIGINT/SIGTERM handlers instead of rclpy's: rclpy's shut the context down at once, so
    # the sample being streamed could be published on one topic and not on the other.
    error = params_file_error(argv)
    if error is None:
        try:
            rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
        except Exception as exc:  # noqa: B902 - rcl reports a bad params file as RCLError
            error = init_error_text(exc)
    if error is not None:
        print(f'gait_planner: {error}', file=sys.stderr)
        return 2
    try:
        node = GaitPlannerNode()
    except (StartupError, ParameterError) as exc:
        print(f'gait_planner: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return 2

    def on_signal(signum, frame):
        node.stop_streaming()  # the sample in flight is published and recorded whole
        rclpy.try_shutdown()   # then spin ends (ExternalShutdownException)
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, on_signal)
    # Everything loaded so far (modules, parameters, the start-up plan) lives as long as the
    # node: keep it out of the garbage collector's scans, which would pause answers for ms.
    gc.collect()
    gc.freeze()
    try:
        rclpy.spin(node, executor=MultiThreadedExecutor(num_threads=EXECUTOR_THREADS))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


class _PendingBag:
    """
    The recorder of a walk until its bag is open: keeps every message, then hands them over.

    The plan finisher opens the real :class:`BagRecorder` off the service's path and calls
    :meth:`attach`; from then on writes go straight to it.  Thread-safe.
    """

    WAIT_S = 30.0

    def __init__(self):
        self._lock = threading.Lock()
        self._buffer = []
        self._target = None
        self._failed = False
        self.cancelled = False
        self._dropped = 0
        self._ready = threading.Event()

    @property
    def path(self):
        """Return the bag folder once open, else None."""
        return getattr(self._target, 'path', None)

    @property
    def dropped(self) -> int:
        """Return the messages dropped here and by the real recorder."""
        target = self._target
        return self._dropped + (int(target.dropped) if target is not None else 0)

    def write(self, topic, stamp_ns, msg) -> bool:
        """Queue one message (see :meth:`BagRecorder.write`)."""
        target = self._target
        if target is None:
            with self._lock:
                target = self._target
                if target is None:
                    if self._failed or self.cancelled:
                        self._dropped += 1
                        return False
                    self._buffer.append((topic, stamp_ns, msg))
                    return True
        return target.write(topic, stamp_ns, msg)

    def attach(self, rec) -> bool:
        """Hand the kept messages to ``rec`` and forward to it; False if cancelled."""
        with self._lock:
            if self.cancelled:
                return False
            for item in self._buffer:
                rec.write(*item)
            self._buffer = []
            self._target = rec
        self._ready.set()
        return True

    def fail(self) -> None:
        """Record that the bag could not be opened: the kept messages are dropped."""
        with self._lock:
            self._failed = True
            self._dropped += len(self._buffer)
            self._buffer = []
        self._ready.set()

    def cancel(self):
        """Stop recording; return the real recorder if it was attached (to close), else None."""
        with self._lock:
            self.cancelled = True
            self._buffer = []
            target = self._target
        self._ready.set()
        return target

    def wait_open(self) -> bool:
        """Wait until the bag is open (True) or will never be (False)."""
        return self._ready.wait(self.WAIT_S) and self._target is not None

    def close(self, summary=None):
        """Wait for the real recorder and close it; raise RecordError if it never opened."""
        if not self.wait_open():
            raise RecordError('(no bag)', 'the bag was never opened')
        return self._target.close(summary=summary)


def _close_and_remove(rec, reason='discarded'):
    """Close a recorder and delete its bag folder; return the folder (str) or None."""
    try:
        rec.close(summary={'ended': reason})
    except Exception:  # noqa: B902
        pass
    path = getattr(rec, 'path', None)
    if path and os.path.isdir(str(path)):
        shutil.rmtree(str(path), ignore_errors=True)
    return str(path) if path else None


if __name__ == '__main__':
    sys.exit(main())
