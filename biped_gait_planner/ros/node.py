"""
The ``gait_planner`` node: parameters, publishers and services that call the walk session.

The node only wires and converts: planning is the core's (:func:`plan_walk`), the walk state
machine the session's (:class:`WalkSession`), the bags :class:`Recording`'s. Threads, and what
each runs:

- the executor threads (``MultiThreadedExecutor``): the services, the parameter callbacks,
  ``~/cmd_vel`` and its driver's timer (:class:`CmdVelInput`), the diagnostics and TF timers;
- the streaming thread (:class:`Streamer`): :meth:`GaitPlannerNode._prepare` packs a sample
  before its absolute deadline, :meth:`GaitPlannerNode._send` publishes it at the deadline and
  records the same bytes (non-blocking); at a takeover it calls :meth:`WalkSession.on_switch`;
- the streamer's prefetch thread: a walk's samples in chunks, ahead of the stream;
- the planning worker (:class:`PlanWorker`): a process that plans, off the stream's GIL;
- the finisher (:class:`Finisher`), after the ~/plan answer is sent: the plan topics
  (:class:`PlanTopics`), opening the bags, the continuity figures and deferred log lines;
- the closer (:class:`Recording`): a walk's bag closes off the stream's path, ``record.tail_s``
  after the walk reaches its final pose, or when it is replaced or stopped; each bag's writer
  thread (:class:`BagRecorder`).
"""

import functools
import os
import signal
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry, Path
from nav_msgs.srv import GetPlan
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from . import diagnostics, process
from .cmd_vel import CmdVelInput
from .command_line import help_text, init_error_text, params_file_error, wants_help
from .convert import path_msg, status_msg
from .parameters import (checked_update, coerce_updates, declare_all, node_values,
                         RefusalLoggingNode)
from .plan_topics import PlanTopics
from .replay import qos_profile
from .requests import request_text, start_and_goal
from .tf import start_pelvis_tf
from ..bag.recorder import QosSpec
from ..core.errors import ParameterError
from ..core.params import (GaitParams, MAX_BAG_BYTES, MAX_REQUEST_STEPS, NODE_NAME,
                           NODE_ONLY, REALTIME_PRIORITY)
from ..stream.finisher import AnswerGate, Finisher
from ..stream.planning import PlanWorker
from ..stream.recording import Recording, unwritable
from ..stream.session import BusyError, plan_error_text, PLAN_ERRORS, WalkSession
from ..stream.streamer import Streamer

SETPOINT_DEPTH = 1000  # one second at 1 kHz: a late burst is not lost by a reliable reader
GIL_SWITCH_INTERVAL_S = 0.0005
PLAN_WAIT_S = 3.0
# The ~/plan answer has one hip pose per this much walk time (~/hip_path: one per 0.05 s):
# a Python client spends about 40 us converting each pose it receives.
RESPONSE_INTERVAL_S = 0.1
TRIM_INTERVAL_S = 2.0
STOP_WAIT_S = 0.8
EXECUTOR_THREADS = 16
SIGNAL_POLL_S = 0.1  # the executor's wait returns this often, so a signal's handler runs


class StartupError(RuntimeError):
    """The node cannot start (unwritable bag folder, invalid parameters)."""


class GaitPlannerNode(RefusalLoggingNode):
    """Plan walks on request and stream them at a fixed rate (SPEC 11)."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        declare_all(self)
        try:
            self._params = GaitParams.from_mapping(node_values(self))
        except ParameterError as exc:
            raise StartupError(str(exc)) from None
        self.add_pre_set_parameters_callback(coerce_updates)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._realtime_priority = int(self.get_parameter(REALTIME_PRIORITY).value)
        self._max_request_steps = int(self.get_parameter(MAX_REQUEST_STEPS).value)
        record_dir = os.path.abspath(os.path.expanduser(self._params.record.directory))
        problem = unwritable(record_dir) if self._params.record.enabled else None
        if problem:
            raise StartupError(f'record.directory = {self._params.record.directory!r}: cannot '
                               f'be written ({problem}); choose a writable folder or set '
                               'record.enabled:=false')
        sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)

        self._topics = {}  # name -> (topic, type, QosSpec): what is published and recorded
        publisher = self._publisher
        self._pub_setpoints, self._pub_joints, self._pub_odom = (
            publisher(n, t, SETPOINT_DEPTH) for n, t in (
                ('setpoints', JointState), ('joint_setpoints', JointState), ('odom', Odometry)))
        self._pub_paths = {name: publisher(name, Path, 1, transient=True)
                           for name in ('hip_path', 'left_ankle_path', 'right_ankle_path')}
        self._pub_trajectory = publisher('trajectory', JointTrajectory, 1, transient=True)
        self._pub_diagnostics = publisher('diagnostics', DiagnosticArray, 10, topic='/diagnostics')
        # Read by the streaming thread for every sample: looked up once here.
        self._setpoints_topic, self._joints_topic, self._odom_topic = (
            p.topic_name for p in (self._pub_setpoints, self._pub_joints, self._pub_odom))

        logger = self.get_logger()
        self._gate = AnswerGate()
        self._finisher = Finisher(self._gate, logger)
        self._recording = Recording(
            record_dir, int(self.get_parameter(MAX_BAG_BYTES).value) or None, self._topics,
            {name: self.get_parameter(name).value for name in NODE_ONLY}, NODE_NAME, logger,
            self._finisher)
        self._streamer = Streamer(None, self._realtime_priority, prepare=self._prepare,
                                  on_switch=lambda old, new: self._session.on_switch(old, new),
                                  logger=logger,
                                  prefetch_gate=self._gate.quiet)
        self._planner = PlanWorker(logger, waiting=self._gate.opened)
        self._session = WalkSession(self._streamer, self._recording, self._finisher,
                                    lambda seg, log: self._plan_topics.announce(seg, log), logger,
                                    planner=self._planner.plan)
        self._plan_topics = PlanTopics(dict(self._pub_paths, trajectory=self._pub_trajectory),
                                       self._topics, self._finisher, self._session, logger,
                                       compute=self._planner.run)
        self._cmd_vel = CmdVelInput(self, self._session, lambda: self._params)
        self._streamer.start()
        self._streamer.shield()  # the other threads cannot hold the GIL while preempted
        self._destroyed = False
        self._counts_lock = threading.Lock()
        self._busy_refusals, self._refusals, self._last_refusal = 0, 0, ''
        self._judge = diagnostics.Judge()  # the diagnostics timer's own
        self._last_trim = 0.0

        # With the MultiThreadedExecutor of main(), requests wait for a plan in progress at most
        # PLAN_WAIT_S, and parameter services and diagnostics never wait for planning.
        plan_service = self.create_service(GetPlan, '~/plan', self._on_plan,
                                           callback_group=ReentrantCallbackGroup())
        self._release_after_send(plan_service)
        triggers = ReentrantCallbackGroup()
        for name, callback in (('~/start', self._on_start), ('~/stop', self._on_stop)):
            self.create_service(Trigger, name, callback, callback_group=triggers)
        self.create_timer(1.0, self._publish_diagnostics)
        start_pelvis_tf(self, self._streamer)

        if self._params.walk.plan_on_startup:
            try:
                self._session.plan(0.0, None, self._params,
                                   autostart=self._params.stream.autostart)
            except PLAN_ERRORS as exc:
                self.get_logger().error(f'start-up plan failed: {plan_error_text(exc)}')
        bags = (f'recording each walk to {record_dir}' if self._params.record.enabled
                else 'not recording (record.enabled false)')
        self.get_logger().info(
            f'gait_planner ready: streaming at {self._params.stream.rate_hz:g} Hz on '
            f'{self._pub_setpoints.topic_name} and {self._pub_joints.topic_name}, '
            f'{self._odom_topic} at {self._params.stream.odom_rate_hz:g} Hz (frame '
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

    def _count(self, name, refusal=None):
        """Run on an executor thread: count a refusal (and keep the last one's text)."""
        with self._counts_lock:
            setattr(self, name, getattr(self, name) + 1)
            if refusal is not None:
                self._last_refusal = refusal

    # ------------------------------------------------------------------ parameters
    def _on_set_parameters(self, params):
        """Run on an executor thread: validate an update as a whole; apply it to next plans."""
        new, reason, updates = checked_update(self, params)
        if new is None and reason:
            return SetParametersResult(successful=False, reason=reason)
        if new is not None:
            self._params = new  # read once per request: no lock (a plan may hold it for long)
            self.get_logger().info('parameters updated (apply to the next plan): '
                                   + ', '.join(f'{k} = {v!r}' for k, v in updates.items()))
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ streaming
    def _prepare(self, segment, k: int, stamp_ns: int) -> functools.partial:
        """Run on the streaming thread before sample ``k``'s deadline: return its send."""
        pos, vel, jpos, jvel, jeff = segment.row(k)
        t = segment.templates
        # Serialised here (about 1 us each), published as such and recorded as the same bytes;
        # ~/odom only every t.odom_every-th sample (stream.odom_rate_hz): else None.
        cart = t.setpoints.pack(stamp_ns, pos, vel)
        joints = t.joints.pack(stamp_ns, jpos, jvel, jeff)
        odom = t.odom_at(k, stamp_ns, pos, vel)
        return functools.partial(self._send, segment, k, stamp_ns, cart, joints, odom)

    def _send(self, segment, k: int, stamp_ns: int, cart: bytes, joints: bytes,
              odom: 'bytes | None' = None) -> None:
        """Run on the streaming thread at the deadline: publish and record sample ``k``."""
        rec = segment.recorder
        # record.tail_s after the final pose the stream goes on unrecorded until the next
        # walk, and the closer closes the bag (off this thread), once this sample is out.
        retire = rec is not None and k > segment.record_last_index
        if retire:
            rec = None
        # Each message is recorded right after it was published (and only then).
        for pub, topic, data in ((self._pub_setpoints, self._setpoints_topic, cart),
                                 (self._pub_joints, self._joints_topic, joints),
                                 (self._pub_odom, self._odom_topic, odom)):
            if data is not None:
                pub.publish(data)
                if rec is not None:
                    rec.write(topic, stamp_ns, data)
        if retire:
            self._recording.retire(segment, 'walk done')

    # ------------------------------------------------------------------ services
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
                self._gate.ends()
        service.send_response = send_response

    def _on_plan(self, request, response):
        """Run on an executor thread: plan from the streamed state, answer the hip path."""
        try:
            return self._answer_plan(request, response)
        except BaseException:
            self._gate.ends()
            raise

    def _answer_plan(self, request, response):
        params = self._params
        session = self._session
        response.plan = Path()
        response.plan.header.frame_id = params.stream.frame_id
        response.plan.header.stamp = self.get_clock().now().to_msg()
        try:
            asked = start_and_goal(request, params.stream.frame_id, params.walk.lateral)
            session.admit(asked.start_x_m, asked.goal_x_m, params, self._max_request_steps)
            # Bounded answer: a request waits at most PLAN_WAIT_S for a plan in progress.
            with session.turn(PLAN_WAIT_S):
                # Ended by send_response (see _release_after_send): the finisher and the
                # prefetch wait until this answer is sent; a quick refusal holds nobody.
                self._gate.begins()
                seg = session.plan(asked.start_x_m, asked.goal_x_m, params,
                                   autostart=params.stream.autostart,
                                   max_steps=self._max_request_steps, side=asked.side)
                self._cmd_vel.driver.on_plan()   # it replaces a velocity walk
        except PLAN_ERRORS as exc:
            refusal = f'~/plan ({request_text(request)}) rejected: {plan_error_text(exc)}'
            if isinstance(exc, BusyError):
                self._count('_busy_refusals')
            self._count('_refusals', refusal)
            self.get_logger().warning(refusal)
            return response
        _, xyz, pitch, yaw = seg.plan.paths(interval_s=RESPONSE_INTERVAL_S, names=('hip',))['hip']
        response.plan = path_msg(xyz, pitch, seg.info.frame_id, seg.start_ns if seg.start_ns
                                 is not None else time.time_ns(), yaw)
        return response

    def _trigger(self, response, action, wait_s):
        """Run a Trigger service's ``action`` under the session's lock, or answer busy."""
        if not self._session.lock.acquire(timeout=wait_s):
            self._count('_busy_refusals')
            response.success = False
            response.message = f'busy: a plan is being computed (waited {wait_s} s)'
            return response
        try:
            response.success, response.message = action()
            return response
        finally:
            self._session.lock.release()

    def _on_start(self, request, response):
        """Run on an executor thread: ~/start."""
        return self._trigger(response, self._session.start, PLAN_WAIT_S)

    def _on_stop(self, request, response):
        """Run on an executor thread: ~/stop (it ends a velocity walk too)."""
        self._cmd_vel.driver.on_plan()
        return self._trigger(response, self._session.stop, STOP_WAIT_S)

    # ---------------------------------------------------------- diagnostics, TF and shutdown
    def diagnostics(self) -> dict:
        """Return the node's state as a flat dict (also published on /diagnostics)."""
        with self._counts_lock:
            counts = dict(self._planner.figures(), plan_busy_refusals=self._busy_refusals,
                          plan_refusals=self._refusals, last_refused_request=self._last_refusal)
        return diagnostics.values(self._streamer, self._session, self._recording, self._params,
                                  self._realtime_priority, counts)

    def _publish_diagnostics(self):
        """Run on the executor (timer): publish and record the status of the recent window."""
        self._trim_when_idle()
        values = self.diagnostics()
        level, message, done = self._judge.status(
            values, self._streamer.position().active,
            self._realtime_priority > 0 and not self._streamer.rt_applied)
        if done:
            self.get_logger().info(done)
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [status_msg('gait_planner: stream', level, message, values)]
        self._pub_diagnostics.publish(msg)
        rec = getattr(self._streamer.position().active, 'recorder', None)
        if rec is not None:
            rec.write(self._topics['diagnostics'][0], time.time_ns(), msg)

    def _trim_when_idle(self):
        """Return freed memory to the system, at most every TRIM_INTERVAL_S, when idle."""
        now = time.monotonic()
        if now - self._last_trim >= TRIM_INTERVAL_S and self._session.wait_idle(0.0):
            self._last_trim = now
            process.trim_heap()

    def stop_streaming(self):
        """Stop the streaming thread after the sample it is publishing (idempotent)."""
        self._streamer.shutdown()

    def destroy_node(self):
        """Stop the stream, close every bag, then destroy the node."""
        if not self._destroyed:
            self._destroyed = True
            active, _, pending = self._streamer.stop()
            self._streamer.shutdown()
            self._finisher.stop()  # open the bags and write the plan topics still queued
            self._recording.stop([(active, 'node shut down'), (pending, 'never started')])
            self._planner.close()
        return super().destroy_node()


def main(args=None):
    """Run the node until SIGINT or SIGTERM; exit 2 on a start-up error (one line)."""
    argv = sys.argv if args is None else list(args)
    if wants_help(argv):
        sys.stdout.write(help_text())
        return 0
    process.limit_malloc_arenas()
    error = params_file_error(argv)
    if error is None:
        # Own SIGINT/SIGTERM handlers instead of rclpy's: rclpy's shut the context down at
        # once, so the sample being streamed could be published on one topic and not another.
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

    stop = threading.Event()

    def on_signal(signum, frame):
        node.stop_streaming()  # the sample in flight is published and recorded whole
        stop.set()  # the context stays up until the executor is done with its wait set
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, on_signal)
    process.freeze_startup_objects()
    executor = MultiThreadedExecutor(num_threads=EXECUTOR_THREADS)
    executor.add_node(node)
    try:
        while not stop.is_set() and executor.context.ok():
            executor.spin_once(timeout_sec=SIGNAL_POLL_S)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
