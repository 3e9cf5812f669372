"""
Replay a bag: republish every topic with its recorded QoS and timing (``biped_gait replay``).

Each topic gets a publisher with the QoS stored in the bag (``offered_qos_profiles``: reliability,
durability, keep-last depth), so transient-local paths and trajectories are latched again.
Messages are read with rosbags in log-time order and their stored CDR bytes are published as
they are (``raw=True``, the default); ``raw=False`` deserialises them with the ROS 2 Jazzy
typestore and converts them to the rclpy message class of their type (imported as ``<pkg>.msg``)
with a small generic converter.  Message ``i`` is published at
``start + (log_time_i - log_time_0) / rate`` on the monotonic clock (absolute deadlines, no
drift).
"""

import array
from dataclasses import dataclass, field
import importlib
import time

import numpy as np
import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosidl_parser.definition import AbstractNestedType, Array, BasicType, NamespacedType

from ..bag.errors import BagError, BagReadError
from ..bag.reader import BagReader

#: How long the replay waits, at its end, for subscribers to acknowledge reliable samples.
ACK_TIMEOUT_S = 5.0

_TYPECODES = {
    'double': 'd', 'float': 'f', 'int8': 'b', 'uint8': 'B', 'int16': 'h', 'uint16': 'H',
    'int32': 'i', 'uint32': 'I', 'int64': 'q', 'uint64': 'Q',
}
_DTYPES = {
    'double': np.float64, 'float': np.float32, 'int8': np.int8, 'uint8': np.uint8,
    'int16': np.int16, 'uint16': np.uint16, 'int32': np.int32, 'uint32': np.uint32,
    'int64': np.int64, 'uint64': np.uint64, 'boolean': np.bool_, 'octet': np.uint8,
    'char': np.uint8,
}


@dataclass(frozen=True)
class ReplayResult:
    """
    What :func:`replay_bag` published.

    Attributes
    ----------
    path : str
        The bag.
    published : dict
        Messages published per (output) topic, over all loops.
    loops : int
        Complete passes through the bag.
    rate : float
        Speed factor.
    duration_s : float
        Wall time of the replay.
    max_late_ms : float
        Largest delay of a publication behind its deadline.
    interrupted : bool
        Whether SIGINT/SIGTERM or an rclpy shutdown ended the replay early.

    """

    path: str
    published: dict = field(default_factory=dict)
    loops: int = 0
    rate: float = 1.0
    duration_s: float = 0.0
    max_late_ms: float = 0.0
    interrupted: bool = False

    def describe(self) -> str:
        """Return one line for the command line tool."""
        total = sum(self.published.values())
        state = ' (interrupted)' if self.interrupted else ''
        return (f'replayed {total} messages on {len(self.published)} topics from {self.path} '
                f'at rate {self.rate:g} in {self.duration_s:.2f} s, {self.loops} loop(s), '
                f'max lateness {self.max_late_ms:.2f} ms{state}')


def message_class(msgtype: str):
    """
    Return the rclpy class of ``pkg/msg/Name``.

    Raises
    ------
    BagError
        If the package's Python messages are not installed.

    """
    pkg, kind, name = msgtype.split('/')
    try:
        return getattr(importlib.import_module(f'{pkg}.{kind}'), name)
    except (ImportError, AttributeError) as err:
        raise BagError(msgtype, f'cannot import the rclpy message class: {err}') from None


def qos_profile(spec) -> QoSProfile:
    """Return the rclpy QoS of a :class:`~biped_gait_planner.bag.qos.QosSpec`."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=spec.history_depth,
        reliability=(ReliabilityPolicy.BEST_EFFORT if spec.reliability == 'best_effort'
                     else ReliabilityPolicy.RELIABLE),
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if spec.durability == 'transient_local'
                    else DurabilityPolicy.VOLATILE))


class RosMessageConverter:
    """Convert rosbags messages to rclpy messages, one cached function per rclpy class."""

    def __init__(self):
        self._cache = {}

    def __call__(self, cls, msg):
        """Return ``msg`` (a rosbags message) as an instance of the rclpy class ``cls``."""
        return self.converter(cls)(msg)

    def converter(self, cls):
        """Return the conversion function to ``cls``."""
        func = self._cache.get(cls)
        if func is None:
            func = self._build(cls)
        return func

    def _nested(self, slot):
        return self.converter(message_class('/'.join(slot.namespaces + [slot.name])))

    def _field(self, slot):
        if isinstance(slot, NamespacedType):
            return self._nested(slot)
        if isinstance(slot, AbstractNestedType):
            value_type = slot.value_type
            if isinstance(value_type, NamespacedType):
                element = self._nested(value_type)
                return lambda value: [element(item) for item in value]
            if isinstance(value_type, BasicType):
                typename = value_type.typename
                if isinstance(slot, Array):
                    dtype = _DTYPES.get(typename)
                    return lambda value: np.array(value, dtype=dtype)
                code = _TYPECODES.get(typename)
                if code is not None:
                    def to_array(value, code=code, dtype=_DTYPES[typename]):
                        out = array.array(code)
                        out.frombytes(np.ascontiguousarray(value, dtype=dtype).tobytes())
                        return out
                    return to_array
                if typename == 'octet':
                    return lambda value: [bytes([int(v)]) for v in value]
                if typename == 'char':
                    return lambda value: [chr(int(v)) for v in value]
                if typename == 'boolean':
                    return lambda value: [bool(v) for v in value]
            return list  # strings
        if isinstance(slot, BasicType):
            if slot.typename == 'octet':
                return lambda value: bytes([int(value)])
            if slot.typename == 'char':
                return lambda value: chr(int(value))
            if slot.typename in ('double', 'float'):
                return float
            if slot.typename == 'boolean':
                return bool
            return int
        return str  # strings, wstrings

    def _build(self, cls):
        fields = []

        def convert(msg):
            out = cls()
            for name, func in fields:
                setattr(out, name, func(getattr(msg, name)))
            return out

        self._cache[cls] = convert
        try:
            fields.extend((name, self._field(slot))
                          for name, slot in zip(cls.get_fields_and_field_types(), cls.SLOT_TYPES))
        except BaseException:
            del self._cache[cls]
            raise
        return convert


def replay_bag(path, rate=1.0, loop=False, topics=None, topic_prefix='',
               wait_for_subscribers=0, wait_timeout_s=10.0, start_delay_s=0.0, raw=True,
               max_loops=None) -> ReplayResult:
    """
    Republish a bag with its recorded QoS and timing.

    Parameters
    ----------
    path : str or os.PathLike
        A closed bag.
    rate : float
        Speed factor (2.0 = twice as fast), > 0.
    loop : bool
        Start again at the end, until interrupted (or ``max_loops``).
    topics : iterable of str, optional
        Only these recorded topics.
    topic_prefix : str
        Prepended to every topic name (e.g. ``/replay``), to keep away from a live node.
    wait_for_subscribers : int
        Before publishing, wait up to ``wait_timeout_s`` until every publisher has this many
        subscriptions.
    wait_timeout_s : float
        Limit of that wait.
    start_delay_s : float
        Sleep after creating the publishers (discovery), before the first message.
    raw : bool
        Publish the stored CDR bytes as they are (default); False: rclpy messages converted
        from the typestore's.
    max_loops : int, optional
        Stop after this many passes (with ``loop``).

    Returns
    -------
    ReplayResult

    Raises
    ------
    BagReadError
        If the bag cannot be read.
    BagError
        If a message type has no rclpy class or the arguments are invalid.

    """
    if not (isinstance(rate, (int, float)) and np.isfinite(rate) and rate > 0):
        raise BagError(path, f'rate = {rate!r}: must be a finite number > 0')
    if topic_prefix and (not topic_prefix.startswith('/') or topic_prefix.endswith('/')):
        raise BagError(path, f'topic_prefix = {topic_prefix!r}: must start with / and not '
                       'end with /')
    with BagReader(path) as bag:
        metas = {name: meta for name, meta in bag.topics.items()
                 if topics is None or name in topics}
    if topics is not None and set(topics) - set(metas):
        raise BagReadError(path, f'no topic {sorted(set(topics) - set(metas))[0]!r} in the bag')
    classes = {name: message_class(meta.msgtype) for name, meta in metas.items()}

    own_context = not rclpy.ok()
    if own_context:
        rclpy.init()
    node = rclpy.create_node('gait_bag_replay')
    publishers = {}
    try:
        for name, meta in metas.items():
            publishers[name] = node.create_publisher(classes[name], topic_prefix + name,
                                                     qos_profile(meta.qos))
        _wait_for_subscribers(publishers, wait_for_subscribers, wait_timeout_s)
        if start_delay_s > 0:
            time.sleep(start_delay_s)
        context = node.context
        result = _play(path, metas, classes, publishers, topic_prefix, rate, loop, raw,
                       max_loops, lambda: not context.ok())
        # A reliable sample not yet acknowledged is lost with its publisher: let the
        # subscribers have the last ones before the publishers go.
        for name, publisher in publishers.items():
            if context.ok() and metas[name].qos.reliability == 'reliable':
                publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S))
        return result
    finally:
        for publisher in publishers.values():
            try:
                node.destroy_publisher(publisher)
            except Exception:  # noqa: B902 - shutting down anyway
                pass
        node.destroy_node()
        if own_context:
            rclpy.try_shutdown()


def _wait_for_subscribers(publishers, count, timeout_s):
    if count <= 0:
        return
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if all(p.get_subscription_count() >= count for p in publishers.values()):
            return
        time.sleep(0.02)


def _play(path, metas, classes, publishers, prefix, rate, loop, raw, max_loops, stopped):
    convert = RosMessageConverter()
    published = {prefix + name: 0 for name in metas}
    started = time.monotonic()
    loops = 0
    max_late = 0.0
    interrupted = False
    try:
        while True:
            with BagReader(path) as bag:
                origin = None
                t0 = time.monotonic_ns()
                for topic, log_ns, data in bag.messages(topics=set(metas), raw=True):
                    if stopped():
                        interrupted = True
                        break
                    if raw:
                        out = bytes(data)
                    else:
                        out = convert(classes[topic],
                                      bag.typestore.deserialize_cdr(data, metas[topic].msgtype))
                    if origin is None:
                        origin = log_ns
                    deadline = t0 + int(max(log_ns - origin, 0) / rate)
                    delay = deadline - time.monotonic_ns()
                    if delay > 0:
                        time.sleep(delay / 1e9)
                    max_late = max(max_late, (time.monotonic_ns() - deadline) / 1e6)
                    publishers[topic].publish(out)
                    published[prefix + topic] += 1
            if interrupted:
                break
            loops += 1
            if not loop or (max_loops is not None and loops >= max_loops):
                break
    except (KeyboardInterrupt, ExternalShutdownException):
        interrupted = True
    return ReplayResult(path=str(path), published=published, loops=loops, rate=float(rate),
                        duration_s=time.monotonic() - started, max_late_ms=max_late,
                        interrupted=interrupted)
