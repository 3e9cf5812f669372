"""
Convert message objects (rclpy or any with the same attributes) to rosbags messages.

The conversion is driven by the rosbags typestore's field definitions of the target type, so
it needs no ROS import: the source only has to carry the fields as attributes (an rclpy message,
a rosbags message of another store, a ``types.SimpleNamespace``).  One converter function is built
per type and cached.  Numeric sequences and arrays become numpy arrays of the field's dtype
(``array.array``, lists, tuples, numpy arrays and bytes are accepted); ``byte`` and ``char`` fields
accept one-byte ``bytes`` and one-character ``str`` as rclpy gives them.
"""

import numpy as np
from rosbags.interfaces import Nodetype

_DTYPES = {
    'bool': np.bool_, 'byte': np.uint8, 'char': np.uint8,
    'int8': np.int8, 'uint8': np.uint8, 'int16': np.int16, 'uint16': np.uint16,
    'int32': np.int32, 'uint32': np.uint32, 'int64': np.int64, 'uint64': np.uint64,
    'float32': np.float32, 'float64': np.float64,
}
_FLOATS = ('float32', 'float64')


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
