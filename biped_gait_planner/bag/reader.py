"""Open a closed rosbag2 bag (mcap or sqlite3) with rosbags: topics, QoS, custom data, messages."""

from dataclasses import dataclass
from pathlib import Path

from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores

from .errors import BagReadError
from .qos import QosSpec

BAG_FILE_SUFFIXES = ('.mcap', '.db3')


@dataclass(frozen=True)
class TopicMeta:
    """
    One topic of a bag.

    Attributes
    ----------
    name : str
        Topic name.
    msgtype : str
        ``pkg/msg/Name``.
    message_count : int
        Messages on the topic.
    qos : QosSpec
        The first offered QoS profile (default if the bag has none).
    qos_profiles : tuple
        Every offered profile, as rosbags ``Qos`` tuples.

    """

    name: str
    msgtype: str
    message_count: int
    qos: QosSpec
    qos_profiles: tuple = ()


def damaged(path, what) -> BagReadError:
    """Return the BagReadError of a damaged or unclosed bag: what is wrong, and the remedy."""
    return BagReadError(path, f'{what}; the bag is damaged or was not closed: salvage its '
                        f'complete messages with "biped_gait recover {path}"')


def bag_folder(path) -> Path:
    """Return the bag folder for a bag folder or for a ``.mcap``/``.db3`` file inside one."""
    path = Path(path)
    if path.suffix in BAG_FILE_SUFFIXES and path.is_file():
        return path.parent
    return path


class BagReader:
    """
    Read a closed bag; use as a context manager.

    Parameters
    ----------
    path : str or os.PathLike
        The bag folder (with ``metadata.yaml``) or its storage file.

    Raises
    ------
    BagReadError
        If the bag is missing, not closed (no ``metadata.yaml``: see ``recover_bag``),
        unreadable, or uses a message type that rosbags cannot decode.

    """

    def __init__(self, path):
        self.path = bag_folder(path)
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self._reader = None
        if not self.path.exists():
            raise BagReadError(self.path, 'no such bag')
        if not self.path.is_dir():
            raise BagReadError(self.path, 'not a bag folder (expected a folder with '
                               'metadata.yaml and a .mcap or .db3 file)')
        if not (self.path / 'metadata.yaml').is_file():
            raise damaged(self.path, 'metadata.yaml is missing')

    def open(self):  # noqa: A003 - the reader protocol of rosbags
        """Open the bag."""
        try:
            reader = Reader(self.path)
            reader.open()
        except Exception as err:  # noqa: B902 - ReaderError, OSError, YAML, struct errors
            raise damaged(self.path, f'cannot read the bag ({err})') from None
        self._reader = reader
        self._connections = {}
        for conn in reader.connections:
            self._connections.setdefault(conn.topic, []).append(conn)
            if conn.msgtype not in self.typestore.fielddefs:
                self._register(conn)
        return self

    def _register(self, conn):
        from rosbags.typesys import get_types_from_idl, get_types_from_msg
        from rosbags.interfaces import MessageDefinitionFormat
        msgdef = conn.msgdef
        try:
            if msgdef.format == MessageDefinitionFormat.IDL:
                types = get_types_from_idl(msgdef.data)
            elif msgdef.format == MessageDefinitionFormat.MSG:
                types = _types_from_concatenated_msg(msgdef.data, conn.msgtype,
                                                     get_types_from_msg)
            else:
                raise ValueError('the bag stores no message definition')
            self.typestore.register(types)
        except Exception as err:  # noqa: B902
            raise BagReadError(self.path, f'topic {conn.topic}: cannot decode type '
                               f'{conn.msgtype}: {err}') from None

    def close(self):
        """Close the bag."""
        reader, self._reader = self._reader, None
        if reader is not None:
            reader.close()

    def __enter__(self):
        """Open the bag."""
        return self.open()

    def __exit__(self, exc_type, exc, tb):
        """Close the bag."""
        self.close()
        return False

    @property
    def custom_data(self) -> dict:
        """Return the metadata ``custom_data`` (key -> str)."""
        return dict(self._reader.storage.metadata.custom or {})

    @property
    def storage(self) -> str:
        """Return ``'mcap'`` or ``'sqlite3'``."""
        files = [str(f.get('path', '')) for f in self._reader.storage.files]
        return 'mcap' if any(f.endswith('.mcap') for f in files) else 'sqlite3'

    @property
    def message_count(self) -> int:
        """Return the number of messages in the bag."""
        return self._reader.message_count

    @property
    def topics(self) -> dict:
        """Return the :class:`TopicMeta` of every topic, by name."""
        result = {}
        for name, conns in self._connections.items():
            profiles = tuple(p for c in conns for p in c.ext.offered_qos_profiles)
            result[name] = TopicMeta(name, conns[0].msgtype, sum(c.msgcount for c in conns),
                                     QosSpec.from_rosbags(profiles), profiles)
        return result

    def messages(self, topics=None, raw=False):
        """
        Yield ``(topic, log_time_ns, message)`` in log-time order.

        Parameters
        ----------
        topics : iterable of str, optional
            Only these topics (default all).
        raw : bool
            Yield the CDR bytes instead of the deserialised rosbags message.

        Raises
        ------
        BagReadError
            If a message cannot be read or decoded.

        """
        conns = [c for name, cs in self._connections.items()
                 if topics is None or name in topics for c in cs]
        if not conns:
            return
        try:
            for conn, stamp, data in self._reader.messages(connections=conns):
                if raw:
                    yield conn.topic, stamp, data
                else:
                    yield conn.topic, stamp, self.typestore.deserialize_cdr(data, conn.msgtype)
        except BagReadError:
            raise
        except Exception as err:  # noqa: B902
            raise damaged(self.path, f'cannot read a message ({err})') from None


def _types_from_concatenated_msg(text, msgtype, get_types_from_msg):
    """Parse a ros2msg definition with its dependencies (``MSG: pkg/msg/Name`` sections)."""
    types = {}
    sep = '=' * 80 + '\n'
    parts = text.split(sep)
    types.update(get_types_from_msg(parts[0], msgtype))
    for part in parts[1:]:
        header, _, body = part.partition('\n')
        name = header.removeprefix('MSG: ').strip()
        if '/msg/' not in name:
            name = name.replace('/', '/msg/', 1)
        types.update(get_types_from_msg(body, name))
    return types
