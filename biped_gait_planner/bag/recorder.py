"""
Record ROS messages to a new rosbag2 bag with rosbags, off the caller's thread.

:class:`BagRecorder` is what the node records its streams with.  ``write`` only appends to a
bounded queue (it never blocks and never does I/O); a background thread converts each message
object to the rosbags ``Stores.ROS2_JAZZY`` class of its type, serialises it with the typestore
(not with ``rclpy.serialization``, see SPEC 14) and writes it.  ``bytes`` are taken as CDR and
written as they are: the node's 1 kHz JointState streams come packed by
:class:`~biped_gait_planner.bag.convert.JointStateTemplate` (the bytes it also publishes).

Crash safety: the writer thread closes the current MCAP chunk and flushes the file every
``flush_interval_s`` (0.25 s by default); for sqlite3 it commits at the same interval.  A bag whose
process was killed (SIGKILL) therefore holds every message older than that interval, and
:func:`biped_gait_planner.bag.recover.recover_bag` salvages them.  The custom data given at
construction is written at once (an MCAP metadata record named ``biped_gait_planner`` in the data
section, or the table ``biped_gait_planner_custom_data`` in the sqlite3 file), so that a salvaged
bag keeps it too.

Custom data written by the recorder itself (the keys of :mod:`biped_gait_planner.bag.keys`):
``gait_planner.version`` (``biped_gait_planner.__version__``, with the early custom data) and, at
``close``, ``gait_planner.summary`` (JSON of the ``summary`` argument, replacing the one given at
construction) and ``recorder`` (YAML: storage, message counts, dropped messages, error).

The bag's ``ros_distro`` is :data:`~biped_gait_planner.bag.storage.ROS_DISTRO` (``jazzy``);
what the recorder does inside rosbags' storage plugins (that rewrite, the early custom data, the
periodic flush) is in :mod:`biped_gait_planner.bag.storage`.
"""

import atexit
import collections
from dataclasses import dataclass, field
import datetime
import json
import os
from pathlib import Path
import re
import threading
import time
import weakref

from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.typesys import get_typestore, Stores
import yaml

from .convert import MessageConverter
from .errors import RecordError
from .keys import KEY_RECORDER, KEY_SUMMARY, KEY_VERSION
from .qos import QosSpec
from .storage import (close_writer, flush_storage, ROS_DISTRO, share_sqlite_connection,
                      write_early_custom_data)
from .. import __version__, threadnames
from ..core.params import STORAGES

__all__ = ['BagInfo', 'BagRecorder', 'close_writer', 'normalize_msgtype', 'QosSpec',
           'RecordError', 'ROS_DISTRO', 'STORAGES']
_PREFIX_RULE = re.compile(r'^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$')
_TOPIC_RULE = re.compile(r'^/[A-Za-z0-9_/~{}]+$')
_MAX_SERIAL = 9999
#: Messages the writer thread writes between two hand-overs of the GIL.
WRITE_BATCH = 16
#: The writer's sleep after each batch: a thread waiting for the GIL (the caller's real-time
#: stream) takes it then. A mere yield would let the writer take it back at once, and the
#: stream wait a whole switch interval.
BATCH_PAUSE_S = 0.0001


@dataclass(frozen=True)
class BagInfo:
    """
    What a closed recorder wrote.

    Attributes
    ----------
    path : str
        The bag folder.
    storage : str
        ``'mcap'`` or ``'sqlite3'``.
    message_counts : dict
        Messages in the bag, by topic (every added topic, zero included).
    dropped : int
        Messages given to ``write`` that are not in the bag (queue full, recorder closed or
        failed).
    error : str or None
        Why recording stopped early (disk full, size limit, ...), else None.
    bytes_written : int
        Serialised message bytes in the bag.

    """

    path: str
    storage: str
    message_counts: dict = field(default_factory=dict)
    dropped: int = 0
    error: str = None
    bytes_written: int = 0

    @property
    def message_count(self) -> int:
        """Return the number of messages in the bag."""
        return sum(self.message_counts.values())


@dataclass
class _Topic:
    name: str
    msgtype: str
    connection: object
    encode: object
    count: int = 0


def normalize_msgtype(msgtype: str) -> str:
    """Return ``pkg/msg/Name`` for ``pkg/msg/Name`` or ``pkg/Name``."""
    parts = str(msgtype).strip().split('/')
    if len(parts) == 2:
        parts = [parts[0], 'msg', parts[1]]
    return '/'.join(parts)


def _custom_value(key, value):
    if not isinstance(key, str) or not key:
        raise ValueError(f'custom_data key {key!r}: must be a non-empty string')
    if isinstance(value, str):
        return value
    return yaml.safe_dump(value, sort_keys=False)


def _summary_text(summary) -> str:
    """Return the ``gait_planner.summary`` text of a summary: JSON (a string as it is)."""
    return summary if isinstance(summary, str) else json.dumps(summary)


_OPEN_RECORDERS = weakref.WeakSet()


@atexit.register
def _close_at_exit():
    for recorder in list(_OPEN_RECORDERS):
        recorder.close()


class BagRecorder:
    """
    Record messages to a new bag folder under ``directory``.

    Parameters
    ----------
    directory : str or os.PathLike
        Folder of the bags; created if missing.  The bag is a new sub-folder named
        ``<prefix>_<YYYYmmddTHHMMSS>`` (local time), with ``_walk<NNNN>`` after it when ``walk``
        is given, e.g. ``gait_planner_20250101T120000_walk0003``; a name that is taken gets a
        serial number ``_0002``, ``_0003``, ... after it.  Names sort by time, then by walk.  An
        existing bag is never overwritten and the bag never lies outside ``directory``.
    storage : str
        ``'mcap'`` (default) or ``'sqlite3'``.
    custom_data : dict, optional
        Metadata ``custom_data`` entries (key -> str; other values are stored as YAML).
    max_queue : int
        Messages waiting for the writer thread at most; more are dropped and counted.
    prefix : str
        First part of the bag name (letters, digits, ``_.-``).
    walk : int, optional
        The walk number the name carries (the node's walks count from 1).
    flush_interval_s : float
        Period of the chunk flush (MCAP) or commit (sqlite3) that makes a killed bag salvageable.
    max_bag_bytes : int, optional
        Stop recording (error ``size limit``) once the serialised messages exceed this size.
    on_error : callable, optional
        Called once, from the writer thread, with the :class:`RecordError` that stopped recording.

    Raises
    ------
    RecordError
        If an argument is invalid or the bag cannot be created in ``directory``.

    """

    def __init__(self, directory, storage='mcap', custom_data=None, max_queue=20000,
                 prefix='walk', flush_interval_s=0.25, max_bag_bytes=None, on_error=None,
                 walk=None):
        self.directory = Path(directory)
        if storage not in STORAGES:
            raise RecordError(directory, f'storage = {storage!r}: must be one of '
                              f'{", ".join(STORAGES)}')
        if not isinstance(prefix, str) or not _PREFIX_RULE.match(prefix):
            raise RecordError(directory, f'prefix = {prefix!r}: must be 1-64 letters, digits '
                              'or _.- and start with a letter or digit')
        if walk is not None and (isinstance(walk, bool) or not isinstance(walk, int)
                                 or walk < 0):
            raise RecordError(directory, f'walk = {walk!r}: must be an integer >= 0')
        if not isinstance(max_queue, int) or max_queue < 1:
            raise RecordError(directory, f'max_queue = {max_queue!r}: must be an integer >= 1')
        if not flush_interval_s > 0:
            raise RecordError(directory, f'flush_interval_s = {flush_interval_s!r}: must be > 0')
        if max_bag_bytes is not None and not max_bag_bytes > 0:
            raise RecordError(directory, f'max_bag_bytes = {max_bag_bytes!r}: must be > 0')
        try:
            self._custom_data = {k: _custom_value(k, v) for k, v in (custom_data or {}).items()}
        except ValueError as err:
            raise RecordError(directory, str(err)) from None
        self._custom_data[KEY_VERSION] = __version__
        self.storage = storage
        self.max_queue = max_queue
        self.flush_interval_s = float(flush_interval_s)
        self.max_bag_bytes = max_bag_bytes
        self._on_error = on_error
        self._typestore = get_typestore(Stores.ROS2_JAZZY)
        self._convert = MessageConverter(self._typestore)
        self._topics = {}
        self._queue = collections.deque()
        self._writer_lock = threading.Lock()
        self._close_lock = threading.RLock()
        self._drop_lock = threading.Lock()
        self._closing = threading.Event()
        self._open = False
        self._finishing = False
        self._closer = None
        self._done = threading.Event()
        self._info = None
        self._error = None
        self._dropped = 0
        self._bytes = 0
        self._writer = None
        self.path = self._create(prefix, walk)
        self._open = True
        self._thread = threading.Thread(target=self._run,
                                        name=f'{threadnames.BAG_WRITER} {self.path.name}',
                                        daemon=True)
        self._thread.start()
        _OPEN_RECORDERS.add(self)

    # --- creation -------------------------------------------------------------------------

    def _create(self, prefix, walk):
        directory = self.directory
        try:
            directory.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise RecordError(directory, f'cannot create the folder: {err.strerror or err}') \
                from None
        if not directory.is_dir():
            raise RecordError(directory, 'is not a folder')
        if not os.access(directory, os.W_OK | os.X_OK):
            raise RecordError(directory, 'the folder is not writable')
        base = directory.resolve()
        stamp = datetime.datetime.now().strftime('%Y%m%dT%H%M%S')
        name = f'{prefix}_{stamp}' + ('' if walk is None else f'_walk{walk:04d}')
        plugin = StoragePlugin.MCAP if self.storage == 'mcap' else StoragePlugin.SQLITE3
        for serial in range(1, _MAX_SERIAL + 1):
            path = base / (name if serial == 1 else f'{name}_{serial:04d}')
            if path.parent != base:  # pragma: no cover - excluded by the prefix rule
                raise RecordError(directory, f'bag name {path.name!r} escapes the folder')
            if os.path.lexists(path):
                continue
            writer = Writer(path, version=9, storage_plugin=plugin)
            try:
                writer.open()
            except WriterError:
                if os.path.lexists(path):
                    continue  # created by someone else meanwhile
                raise RecordError(directory, f'cannot create the bag {path.name}') from None
            except OSError as err:
                raise RecordError(directory, f'cannot create the bag {path.name}: '
                                  f'{err.strerror or err}') from None
            self._writer = writer
            try:
                if self.storage == 'sqlite3':
                    # The writer thread uses the database too (always under _writer_lock).
                    share_sqlite_connection(writer.storage)
                write_early_custom_data(writer.storage, self.storage, self._custom_data)
            except OSError as err:
                self._abort()
                raise RecordError(path, f'cannot write the bag: {err.strerror or err}') \
                    from None
            return path
        raise RecordError(directory, f'more than {_MAX_SERIAL} bags named {name}*')

    # --- public API -----------------------------------------------------------------------

    @property
    def dropped(self) -> int:
        """Return the number of messages dropped so far."""
        return self._dropped

    @property
    def queued(self) -> int:
        """Return the number of messages waiting for the writer thread."""
        return len(self._queue)

    @property
    def message_counts(self) -> dict:
        """Return the messages written so far, by topic."""
        return {name: topic.count for name, topic in self._topics.items()}

    @property
    def error(self):
        """Return the :class:`RecordError` that stopped recording, or None."""
        return self._error

    def add_topic(self, name: str, msgtype: str, qos: QosSpec = None):
        """
        Add a topic; its QoS is stored as ``offered_qos_profiles`` in the bag.

        Parameters
        ----------
        name : str
            Absolute topic name, e.g. ``/gait_planner/setpoints``.
        msgtype : str
            ``pkg/msg/Name`` (or ``pkg/Name``), known to the ROS 2 Jazzy typestore.
        qos : QosSpec, optional
            The offered QoS (default: reliable, volatile, depth 10).

        Raises
        ------
        RecordError
            For a bad or duplicate name, an unknown type, or a closed recorder.

        """
        qos = QosSpec() if qos is None else qos
        msgtype = normalize_msgtype(msgtype)
        if not isinstance(name, str) or not _TOPIC_RULE.match(name) or '//' in name:
            raise RecordError(self.path, f'topic name {name!r}: must be absolute, e.g. /a/b')
        if not isinstance(qos, QosSpec):
            raise RecordError(self.path, f'topic {name}: qos = {qos!r}: must be a QosSpec')
        if not self._convert.knows(msgtype):
            raise RecordError(self.path, f'topic {name}: message type {msgtype!r} is not a '
                              'ROS 2 Jazzy type known to rosbags')
        with self._close_lock:
            if not self._open or self._finishing:
                raise RecordError(self.path, f'topic {name}: the recorder is closed')
            if name in self._topics:
                raise RecordError(self.path, f'topic {name}: added twice')
            with self._writer_lock:
                try:
                    connection = self._writer.add_connection(
                        name, msgtype, typestore=self._typestore,
                        offered_qos_profiles=[qos.to_rosbags()])
                except (WriterError, OSError) as err:
                    raise RecordError(self.path, f'topic {name}: {err}') from None
            self._topics[name] = _Topic(name, msgtype, connection, self._encoder(msgtype))

    def _encoder(self, msgtype):
        convert = self._convert.converter(msgtype)
        serialize = self._typestore.serialize_cdr
        return lambda msg: serialize(convert(msg), msgtype)

    def write(self, name: str, stamp_ns: int, msg) -> bool:
        """
        Queue one message for writing; never blocks.

        Parameters
        ----------
        name : str
            A topic added with :meth:`add_topic`.
        stamp_ns : int
            Log time of the message in ns (the node uses the publication time).
        msg : object
            An rclpy message, a rosbags message, or any object with the message's fields as
            attributes.  It must not be changed after this call (it is converted later).
            ``bytes`` are taken as the message's CDR serialisation and written as they are.

        Returns
        -------
        bool
            True if queued; False if dropped (queue full, recorder closed or failed).

        Raises
        ------
        RecordError
            If ``name`` was never added (a programming error).

        """
        topic = self._topics.get(name)
        if topic is None:
            raise RecordError(self.path, f'topic {name!r} was not added')
        if not self._open or self._finishing or self._error is not None \
                or len(self._queue) >= self.max_queue:
            with self._drop_lock:
                self._dropped += 1
            return False
        self._queue.append((topic, stamp_ns, msg))
        return True

    def close(self, summary=None) -> BagInfo:
        """
        Write everything queued, the custom data and the index; close the bag.

        Safe to call from any thread and more than once (later calls return the same
        :class:`BagInfo`).  Messages written after ``close`` started are dropped and counted.

        Parameters
        ----------
        summary : dict, optional
            Stored as JSON under ``custom_data['gait_planner.summary']`` (a string as it is).

        """
        with self._close_lock:
            if self._info is not None:
                return self._info
            wait = self._finishing
            if wait and self._closer == threading.get_ident():
                # Re-entered (a signal handler interrupted close): report what is known.
                return self._make_info()
            self._finishing = True
            self._closer = threading.get_ident()
        if wait:  # another thread is closing: wait for it
            self._done.wait()
            return self._info
        try:
            return self._finish(summary)
        finally:
            self._done.set()

    def _finish(self, summary):
        self._closing.set()
        if threading.current_thread() is self._thread:
            self._drain()
        else:
            self._thread.join()
        with self._drop_lock:  # raced past the closed check in write: not in the bag
            self._dropped += len(self._queue)
            self._queue.clear()
        with self._close_lock:
            custom = dict(self._custom_data)
            if summary is not None:
                custom[KEY_SUMMARY] = _summary_text(summary)
            with self._writer_lock:
                writer, self._writer = self._writer, None
                custom[KEY_RECORDER] = yaml.safe_dump({
                    'storage': self.storage,
                    'message_counts': self.message_counts,
                    'dropped': self._dropped,
                    'error': None if self._error is None else str(self._error),
                }, sort_keys=False)
                try:
                    for key, value in custom.items():
                        writer.set_custom_data(key, value)
                finally:
                    try:
                        close_writer(writer, self.storage)
                    except Exception as err:  # noqa: B902 - disk full etc.: keep the reason
                        self._set_error(f'cannot finish the bag: {err}')
                        try:
                            writer.abort()
                        except Exception:  # noqa: B902
                            pass
            self._open = False
            self._info = self._make_info()
            _OPEN_RECORDERS.discard(self)
            return self._info

    def __enter__(self):
        """Return the recorder."""
        return self

    def __exit__(self, exc_type, exc, tb):
        """Close the recorder (also after an exception: what was written is kept)."""
        self.close()
        return False

    # --- writer thread --------------------------------------------------------------------

    def _make_info(self):
        return BagInfo(path=str(self.path), storage=self.storage,
                       message_counts=self.message_counts, dropped=self._dropped,
                       error=None if self._error is None else str(self._error),
                       bytes_written=self._bytes)

    def _run(self):
        # Asleep until the next flush (or close): the messages of one flush interval are then
        # written in one go, which costs a third less CPU per message than waking every few
        # milliseconds (cold caches). A few messages at a time, then the GIL goes to the
        # caller's real-time thread.
        threadnames.name_os_thread()
        queue = self._queue
        next_flush = time.monotonic() + self.flush_interval_s
        while True:
            self._closing.wait(max(next_flush - time.monotonic(), 0.0))
            closing = self._closing.is_set()
            next_flush = time.monotonic() + self.flush_interval_s
            while queue:
                self._write_batch([queue.popleft() for _ in range(min(len(queue), WRITE_BATCH))])
                time.sleep(BATCH_PAUSE_S)
                if time.monotonic() >= next_flush:
                    break  # behind: flush what is written, then go on at once
            if closing and not queue:
                return
            self._flush()

    def _drain(self):
        queue = self._queue
        while queue:
            self._write_batch([queue.popleft() for _ in range(min(len(queue), WRITE_BATCH))])

    def _write_batch(self, items):
        """
        Write queued ``(topic, stamp_ns, msg)`` items in order, under one writer lock.

        The first item that cannot be written fails the recorder (see :meth:`_fail`); it and
        every later item are dropped and counted.
        """
        limit = self.max_bag_bytes
        written = 0
        reason = None  # why the item at ``written`` could not be written
        with self._writer_lock:
            writer = self._writer
            if writer is not None and self._error is None:
                write = writer.write
                for topic, stamp_ns, msg in items:
                    try:
                        data = msg if type(msg) is bytes else topic.encode(msg)
                    except Exception as err:  # noqa: B902 - a message that does not fit its type
                        reason = (f'topic {topic.name}: cannot convert a {type(msg).__name__} '
                                  f'to {topic.msgtype}: {err}')
                        break
                    if limit is not None and self._bytes + len(data) > limit:
                        reason = f'size limit: the bag would exceed max_bag_bytes = {limit}'
                        break
                    try:
                        write(topic.connection, int(stamp_ns), data)
                    except Exception as err:  # noqa: B902 - OSError (disk full), WriterError
                        why = err.strerror if isinstance(err, OSError) and err.strerror else err
                        reason = f'cannot write to the bag: {why}'
                        break
                    topic.count += 1
                    self._bytes += len(data)
                    written += 1
        if written == len(items):
            return
        if reason is not None:
            self._fail(reason, drops=len(items) - written)
        else:  # closed or failed before: not in the bag
            with self._drop_lock:
                self._dropped += len(items) - written

    def _flush(self):
        reason = None
        with self._writer_lock:
            writer = self._writer
            if writer is None or writer.storage is None or self._error is not None:
                return
            try:
                flush_storage(writer.storage, self.storage)
            except Exception as err:  # noqa: B902
                reason = err.strerror if isinstance(err, OSError) and err.strerror else err
        if reason is not None:
            self._fail(f'cannot write to the bag: {reason}', drops=0)

    def _set_error(self, reason):
        if self._error is None:
            self._error = RecordError(self.path, reason)

    def _fail(self, reason, drops):
        first = self._error is None
        self._set_error(reason)
        with self._drop_lock:
            self._dropped += drops
        if first and self._on_error is not None:
            try:
                self._on_error(self._error)
            except Exception:  # noqa: B902 - the callback must not kill the writer thread
                pass

    def _abort(self):
        writer, self._writer = self._writer, None
        if writer is not None:
            try:
                writer.abort()
            except Exception:  # noqa: B902
                pass
