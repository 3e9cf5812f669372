"""
The plan topics of a streamed walk, made and published by the finisher.

``~/hip_path``, ``~/left_ankle_path``, ``~/right_ankle_path`` and ``~/trajectory``.

~/plan answers first; the finisher then has the messages made and serialised in a worker
process (:func:`plan_topic_bytes`), publishes those bytes and records them in the walk's bag.
Made in the node they held its GIL for hundreds of milliseconds per walk, the stream waiting
(a 40-step walk: 40 ms of Python, and rclpy's serialisation of each path, one C call holding
the GIL, 5-9 ms). Topics of a walk that a newer walk was announced after are recorded but not
published: the latched topics end with the newest.
"""

import functools
import threading
import time

from rosbags.typesys import get_typestore, Stores

from .convert import plan_paths, trajectory_msg
from ..bag.convert import MessageConverter


@functools.lru_cache(maxsize=1)
def _converter() -> MessageConverter:
    """Return the converter to the rosbags Jazzy typestore (one per process)."""
    return MessageConverter(get_typestore(Stores.ROS2_JAZZY))


def cdr_bytes(msg) -> bytes:
    """
    Return the CDR serialisation of an rclpy message, as the bag recorder makes it.

    Parameters
    ----------
    msg : object
        An rclpy message of a ROS 2 Jazzy type.

    Returns
    -------
    bytes
        Its CDR bytes (the rosbags typestore's, not ``rclpy.serialization``'s: SPEC 14).

    """
    msgtype = '/'.join(type(msg).__module__.split('.')[:2] + [type(msg).__name__])
    convert = _converter()
    return bytes(convert.typestore.serialize_cdr(convert(msgtype, msg), msgtype))


def plan_topic_bytes(plan, frame_id: str, start_ns: int) -> dict:
    """
    Return the plan topics of a walk, serialised (it runs in a worker process).

    Parameters
    ----------
    plan : WalkPlan
        The walk.
    frame_id : str
        The frame of its messages.
    start_ns : int
        The stamp of its first sample (the messages' header stamp).

    Returns
    -------
    dict
        ``{'hip_path': bytes, 'left_ankle_path': ..., 'right_ankle_path': ..., 'trajectory':
        ...}``: CDR bytes, published and recorded as they are.

    """
    msgs = plan_paths(plan, frame_id, start_ns)
    msgs['trajectory'] = trajectory_msg(plan, frame_id, start_ns)
    return {name: cdr_bytes(msg) for name, msg in msgs.items()}


class PlanTopics:
    """
    The latched plan publishers, and the announcements of the walks that stream.

    ``publishers`` maps each topic's name (``hip_path``, ..., ``trajectory``) to its
    publisher; ``topics`` the names to (topic, type, QoS) as recorded; ``logger`` has
    ``info`` and ``warning``; ``compute(func, *args)`` runs :func:`plan_topic_bytes` (the
    node's :meth:`~..stream.planning.PlanWorker.run`: in a worker process, off the GIL).
    """

    def __init__(self, publishers, topics, finisher, session, logger, compute=None):
        self._publishers = publishers
        self._compute = compute or (lambda func, *args: func(*args))
        self._topics = topics
        self._finisher = finisher
        self._session = session
        self._logger = logger
        self._lock = threading.Lock()  # the sequence and the publishing
        self._seq = 0

    def announce(self, seg, log) -> None:
        """Run under the session's lock: queue the walk's plan topics for the finisher."""
        with self._lock:
            self._seq += 1
            seq = self._seq
        self._finisher.submit(self._finish, seg, seg.start_ns, log, seq)

    def _finish(self, seg, start_ns, log, seq):
        """Run on the finisher thread: make, publish and record the plan topics."""
        if seg.info.discarded:
            return
        self._finisher.gate.wait()
        t0 = time.monotonic()
        msgs = self._compute(plan_topic_bytes, seg.plan, seg.info.frame_id, start_ns)
        self._finisher.gate.wait()
        self._session.continuity_for(seg)
        with self._lock:
            if seq == self._seq:
                for name, msg in msgs.items():
                    try:
                        self._publishers[name].publish(msg)
                    except Exception as exc:  # noqa: B902 - e.g. shutting down: still record
                        self._logger.warning(f'cannot publish {name}: {exc}')
        rec = seg.recorder
        if rec is not None:
            now = time.time_ns()
            for name, msg in msgs.items():
                rec.write(self._topics[name][0], now, msg)
        if log:
            plan, st = seg.plan, seg.plan.stability
            self._logger.info(
                f'walk {seg.info.walk} ({seg.info.kind}): {plan.num_steps} steps, '
                f'{plan.duration_s:.3f} s from x = {seg.info.start_x_m:.4g} to '
                f'{plan.goal_x_m:.4g} m, '
                + ('' if seg.info.strides is None else 'velocity walk: (vx, vy, wz) = '
                   f'{_command_text(seg.info.strides)}, ')
                + ('' if seg.info.goal_y_m is None else f'y = {seg.info.goal_y_m:.4g} m, ')
                + (f'yaw = {seg.info.goal_yaw_rad:.4g} rad, ' if seg.info.goal_yaw_rad else '')
                + f'ZMP margin {plan.min_margin_m * 1e3:.1f} mm '
                f'(single support {st.margin_m * 1e3:.1f} mm, double support '
                f'{st.double_support_margin_m * 1e3:.1f} mm), first sample at '
                f'{_clock_text(start_ns)} (stamp {start_ns}) at {seg.rate_hz:g} Hz (plan topics '
                f'done {time.monotonic() - t0:.3f} s later)')


def _command_text(strides):
    """Return a velocity walk's first command, ``(0.15, 0, 0.3)`` (``stop`` when none)."""
    return 'stop' if not strides else '(' + ', '.join(f'{v:.4g}' for v in strides[0]) + ')'


def _clock_text(stamp_ns):
    """Return a stamp as local clock time, ``17:26:22.302``."""
    return time.strftime('%H:%M:%S', time.localtime(stamp_ns // 1_000_000_000)) + \
        f'.{stamp_ns // 1_000_000 % 1000:03d}'
