"""
Convert message objects (rclpy or any with the same attributes) to rosbags messages.

The conversion is driven by the rosbags typestore's field definitions of the target type, so
it needs no ROS import: the source only has to carry the fields as attributes (an rclpy message,
a rosbags message of another store, a ``types.SimpleNamespace``).  One converter function is built
per type and cached.  Numeric sequences and arrays become numpy arrays of the field's dtype
(``array.array``, lists, tuples, numpy arrays and bytes are accepted); ``byte`` and ``char`` fields
accept one-byte ``bytes`` and one-character ``str`` as rclpy gives them.

:class:`JointStateTemplate` packs the node's ``sensor_msgs/msg/JointState`` streams straight to
CDR bytes, which the node publishes and records as they are.
"""

import struct
import sys
from typing import Sequence

import numpy as np
from rosbags.interfaces import Nodetype

_DTYPES = {
    'bool': np.bool_, 'byte': np.uint8, 'char': np.uint8,
    'int8': np.int8, 'uint8': np.uint8, 'int16': np.int16, 'uint16': np.uint16,
    'int32': np.int32, 'uint32': np.uint32, 'int64': np.int64, 'uint64': np.uint64,
    'float32': np.float32, 'float64': np.float64,
}
_FLOATS = ('float32', 'float64')
#: Whether the host is little endian, as the CDR that :class:`JointStateTemplate` writes.
LITTLE_ENDIAN = sys.byteorder == 'little'


def _byte(value):
    if isinstance(value, (bytes, bytearray)):
        return value[0] if value else 0
    if isinstance(value, str):
        return ord(value) if value else 0
    return int(value)


def _scalar(typename):
    if typename in _FLOATS:
        return float
    if typename == 'bool':
        return bool
    if typename == 'string' or typename == 'wstring':
        return str
    if typename in ('byte', 'char'):
        return _byte
    return int


def _numeric_sequence(dtype):
    def convert(value):
        if isinstance(value, np.ndarray):
            return value.astype(dtype, copy=True)
        if isinstance(value, (bytes, bytearray)) and dtype == np.uint8:
            return np.frombuffer(bytes(value), dtype=np.uint8).copy()
        if isinstance(value, (list, tuple)) and value and isinstance(value[0], bytes):
            return np.frombuffer(b''.join(value), dtype=np.uint8).copy()
        return np.array(value, dtype=dtype)
    return convert


class MessageConverter:
    """
    Build and cache converters to the message classes of one rosbags typestore.

    Parameters
    ----------
    typestore : rosbags.typesys.store.Typestore
        The store whose message classes are produced (e.g. ``Stores.ROS2_JAZZY``).

    """

    def __init__(self, typestore):
        self.typestore = typestore
        self._cache = {}

    def knows(self, msgtype: str) -> bool:
        """Return whether the typestore defines ``msgtype`` (``pkg/msg/Name``)."""
        return msgtype in self.typestore.fielddefs

    def __call__(self, msgtype: str, msg):
        """
        Return ``msg`` as a rosbags message of ``msgtype``.

        A rosbags message of exactly that class is returned unchanged.

        Raises
        ------
        KeyError
            If the typestore does not define ``msgtype``.
        AttributeError, TypeError, ValueError
            If ``msg`` lacks a field or a value does not fit it.

        """
        return self.converter(msgtype)(msg)

    def converter(self, msgtype: str):
        """Return the cached conversion function of ``msgtype``."""
        func = self._cache.get(msgtype)
        if func is None:
            func = self._build(msgtype)
        return func

    def _element(self, node):
        kind, detail = node
        if kind == Nodetype.NAME:
            return self.converter(detail)
        if kind == Nodetype.BASE:
            return _scalar(detail[0])
        raise TypeError(f'nested sequence type {node!r} is not supported')

    def _field(self, node):
        kind, detail = node
        if kind == Nodetype.BASE:
            return _scalar(detail[0])
        if kind == Nodetype.NAME:
            return self.converter(detail)
        sub, _ = detail
        if sub[0] == Nodetype.BASE and sub[1][0] in _DTYPES:
            return _numeric_sequence(_DTYPES[sub[1][0]])
        element = self._element(sub)
        return lambda value: [element(item) for item in value]

    def _build(self, msgtype):
        cls = self.typestore.types[msgtype]
        _, fielddefs = self.typestore.fielddefs[msgtype]
        # Placeholder first, so that recursive types resolve to the same function.
        fields = []

        def convert(msg):
            if type(msg) is cls:
                return msg
            return cls(*[func(getattr(msg, name)) for name, func in fields])

        self._cache[msgtype] = convert
        try:
            fields.extend((name, self._field(node)) for name, node in fielddefs)
        except BaseException:
            del self._cache[msgtype]
            raise
        return convert


def _pad(buf, align):
    """Pad ``buf`` (CDR payload after the 4-byte encapsulation header) to ``align``."""
    rem = (len(buf) - 4) % align
    if rem:
        buf += b'\x00' * (align - rem)


def _encode_strings(buf, strings):
    buf += struct.pack('<I', len(strings))
    for text in strings:
        data = text.encode('utf-8')
        _pad(buf, 4)
        buf += struct.pack('<I', len(data) + 1)
        buf += data
        buf += b'\x00'


class JointStateTemplate:
    """
    The CDR bytes of ``sensor_msgs/msg/JointState`` with a fixed frame and joint names.

    Only the stamp, the positions, the velocities and (``effort``) the efforts change from
    message to message (else the effort is empty), so the message is one precompiled
    :class:`struct.Struct` with the constant parts as byte fields: about a microsecond per
    message.  The bytes equal the typestore's (tested); the node publishes them as a
    serialised message and records the same bytes.

    Parameters
    ----------
    frame_id : str
        ``header.frame_id`` of every message.
    names : sequence of str
        ``name``; ``position`` and ``velocity`` have one value per name.
    effort : bool
        Whether ``effort`` has one value per name too (``~/joint_setpoints``) or none.

    """

    def __init__(self, frame_id: str, names, effort: bool = False):
        if not LITTLE_ENDIAN:
            raise RuntimeError('JointStateTemplate writes little-endian CDR: big-endian host')
        self.frame_id = str(frame_id)
        self.names = tuple(str(n) for n in names)
        self.effort = bool(effort)
        n = len(self.names)
        frame = self.frame_id.encode('utf-8')
        buf = bytearray(b'\x00\x01\x00\x00' + bytes(8))  # encapsulation, stamp
        buf += struct.pack('<I', len(frame) + 1) + frame + b'\x00'
        _pad(buf, 4)
        _encode_strings(buf, list(self.names))
        cuts = []
        arrays = 3 if self.effort else 2   # position, velocity[, effort]
        for _ in range(arrays):
            _pad(buf, 4)
            buf += struct.pack('<I', n)
            if n:
                _pad(buf, 8)
            cuts.append(len(buf))
            buf += bytes(8 * n)
        if not self.effort:
            _pad(buf, 4)
            buf += struct.pack('<I', 0)  # an empty effort
        starts = [12] + [at + 8 * n for at in cuts]
        self._parts = tuple(bytes(buf[a:b]) for a, b in zip(starts, cuts + [len(buf)]))
        layout = f'{n}d'.join(f'{len(part)}s' for part in self._parts)
        self._struct = struct.Struct(f'<4siI{layout}')
        self.size = self._struct.size

    def pack(self, stamp_ns: int, position, velocity, effort=()) -> bytes:
        """Return the message stamped ``stamp_ns`` (integer ns) with these values."""
        sec, nanosec = divmod(stamp_ns, 1_000_000_000)
        if self.effort:
            head, first, second, tail = self._parts
            return self._struct.pack(b'\x00\x01\x00\x00', sec, nanosec, head, *position,
                                     first, *velocity, second, *effort, tail)
        head, middle, tail = self._parts
        return self._struct.pack(b'\x00\x01\x00\x00', sec, nanosec, head, *position, middle,
                                 *velocity, tail)


class OdometryTemplate:
    """
    The CDR bytes of ``nav_msgs/msg/Odometry`` with a fixed frame, child frame and covariances.

    Only the stamp, the pose (position, orientation: 7 values) and the twist (linear, angular:
    6 values) change; both covariances are zero (the planned pose has no uncertainty to
    state). As :class:`JointStateTemplate`: one precompiled :class:`struct.Struct`, bytes equal
    to the typestore's (tested), published and recorded as they are.

    Parameters
    ----------
    frame_id : str
        ``header.frame_id`` (``stream.frame_id``).
    child_frame_id : str
        ``child_frame_id`` (``pelvis``): the frame the twist is expressed in (REP 105).

    """

    def __init__(self, frame_id: str, child_frame_id: str = 'pelvis'):
        if not LITTLE_ENDIAN:
            raise RuntimeError('OdometryTemplate writes little-endian CDR: big-endian host')
        self.frame_id, self.child_frame_id = str(frame_id), str(child_frame_id)
        buf = bytearray(b'\x00\x01\x00\x00' + bytes(8))  # encapsulation, stamp
        for text in (self.frame_id, self.child_frame_id):
            data = text.encode('utf-8')
            _pad(buf, 4)
            buf += struct.pack('<I', len(data) + 1) + data + b'\x00'
        _pad(buf, 8)
        head = bytes(buf[12:])
        covariance = bytes(8 * 36)
        self._struct = struct.Struct(f'<4siI{len(head)}s7d{len(covariance)}s6d'
                                     f'{len(covariance)}s')
        self._head, self._covariance = head, covariance
        self.size = self._struct.size

    def pack(self, stamp_ns: int, pose: Sequence[float], twist: Sequence[float]) -> bytes:
        """Return the message stamped ``stamp_ns`` (integer ns) with this pose and twist."""
        sec, nanosec = divmod(stamp_ns, 1_000_000_000)
        cov = self._covariance
        return self._struct.pack(b'\x00\x01\x00\x00', sec, nanosec, self._head, *pose, cov,
                                 *twist, cov)
