"""
Salvage the complete messages of a bag whose writer died (SIGKILL, power loss, disk full).

A killed bag has no ``metadata.yaml`` and, for MCAP, no summary and footer, so rosbags cannot
open it.  :func:`recover_bag` reads what is on disk sequentially and writes every complete
message into a new, closed bag:

- MCAP: the records are scanned in file order with the ``mcap`` library's record parsers (each
  record is parsed only when its whole body is present; chunks are decompressed and their
  records parsed the same way), keeping schemas, channels (with their ``offered_qos_profiles``),
  messages and metadata; the scan stops at the first truncated or damaged record.
- sqlite3: a copy of the database (with its journal) is opened, so that sqlite rolls back the
  unfinished transaction; every committed message is kept.

The custom data are those written at the start of recording by
:class:`~biped_gait_planner.bag.recorder.BagRecorder` (and those of the closing metadata if the
bag was closed after all: those replace the early ones), plus ``recovered_from`` (the source
bag) and ``recovered_messages`` (keys of :mod:`biped_gait_planner.bag.keys`).
"""

from dataclasses import dataclass, field
import io
import mmap
import os
from pathlib import Path
import shutil
import sqlite3
import tempfile

from mcap.data_stream import ReadDataStream
from mcap.records import Channel, Chunk, Message, Metadata, Schema
from mcap.stream_reader import get_chunk_data_stream
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import get_types_from_idl, get_types_from_msg, get_typestore, Stores
import yaml

from .errors import BagReadError, RecordError
from .keys import KEY_RECOVERED_FROM, KEY_RECOVERED_MESSAGES
from .reader import bag_folder
from .storage import close_writer, EARLY_METADATA_NAME, EARLY_TABLE

_MAGIC = b'\x89MCAP0\r\n'
_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK, _OP_METADATA = 0x03, 0x04, 0x05, 0x06, 0x0C
_OP_FOOTER, _OP_DATA_END = 0x02, 0x0F


@dataclass(frozen=True)
class RecoverResult:
    """
    What :func:`recover_bag` salvaged.

    Attributes
    ----------
    source : str
        The damaged bag.
    path : str
        The new, closed bag.
    storage : str
        Storage of both bags (``'mcap'`` or ``'sqlite3'``).
    message_counts : dict
        Recovered messages by topic.
    complete : bool
        Whether the source ended cleanly (MCAP footer found / sqlite3 metadata present), i.e. it
        had been closed after all.
    lost_bytes : int
        MCAP bytes after the last complete record (0 for sqlite3).
    custom_data : dict
        The custom data of the new bag.

    """

    source: str
    path: str
    storage: str
    message_counts: dict = field(default_factory=dict)
    complete: bool = False
    lost_bytes: int = 0
    custom_data: dict = field(default_factory=dict)

    @property
    def recovered(self) -> int:
        """Return the number of recovered messages."""
        return sum(self.message_counts.values())

    def describe(self) -> str:
        """Return one line for the command line tool."""
        state = 'closed' if self.complete else 'unfinished'
        return (f'recovered {self.recovered} messages on {len(self.message_counts)} topics from '
                f'the {state} bag {self.source} into {self.path}'
                + (f' ({self.lost_bytes} truncated bytes dropped)' if self.lost_bytes else ''))


def _storage_file(folder):
    for suffix, storage in (('.mcap', 'mcap'), ('.db3', 'sqlite3')):
        files = sorted(folder.glob(f'*{suffix}'))
        if len(files) > 1:
            raise BagReadError(folder, f'more than one {suffix} file: not supported')
        if files:
            return files[0], storage
    raise BagReadError(folder, 'no .mcap or .db3 file in the bag folder')


def _default_out(folder):
    for serial in range(1, 1000):
        suffix = '_recovered' if serial == 1 else f'_recovered{serial}'
        out = folder.with_name(folder.name + suffix)
        if not out.exists():
            return out
    raise RecordError(folder.parent, f'too many recovered copies of {folder.name}')


class _Output:
    """The new bag: connections created as channels appear."""

    def __init__(self, out, storage):
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
        self.writer = Writer(out, version=9, storage_plugin=plugin)
        try:
            self.writer.open()
        except (WriterError, OSError) as err:
            raise RecordError(out, f'cannot create the recovered bag: {err}') from None
        self.connections = {}
        self.counts = {}

    def add(self, key, topic, msgtype, msgdef, encoding, qos_profiles, serialization='cdr'):
        if msgtype not in self.typestore.fielddefs and msgdef:
            try:
                if encoding == 'ros2idl':
                    types = get_types_from_idl(msgdef)
                else:
                    from .reader import _types_from_concatenated_msg
                    types = _types_from_concatenated_msg(msgdef, msgtype, get_types_from_msg)
                self.typestore.register(types)
            except Exception:  # noqa: B902 - keep going: the definition is stored as it is
                pass
        if msgtype in self.typestore.fielddefs:
            msgdef_out, _ = self.typestore.generate_msgdef(msgtype, ros_version=2)
            rihs01 = self.typestore.hash_rihs01(msgtype)
        else:
            msgdef_out, rihs01 = msgdef or '', 'RIHS01_' + '0' * 64
        self.connections[key] = self.writer.add_connection(
            topic, msgtype, msgdef=msgdef_out, rihs01=rihs01,
            serialization_format=serialization, offered_qos_profiles=qos_profiles)
        self.counts.setdefault(topic, 0)

    def write(self, key, stamp, data):
        conn = self.connections.get(key)
        if conn is None:
            return
        self.writer.write(conn, stamp, data)
        self.counts[conn.topic] += 1


def recover_bag(path, out=None) -> RecoverResult:
    """
    Write every complete message of a (killed) bag into a new, readable bag.

    Parameters
    ----------
    path : str or os.PathLike
        The damaged bag folder (or its ``.mcap`` / ``.db3`` file).
    out : str or os.PathLike, optional
        Folder of the new bag; must not exist.  Default: ``<bag>_recovered`` beside the source
        (``_recovered2``, ... if taken).

    Returns
    -------
    RecoverResult

    Raises
    ------
    BagReadError
        If the source is missing or not an MCAP/sqlite3 bag at all.
    RecordError
        If the new bag cannot be written (or ``out`` exists).

    """
    folder = bag_folder(path)
    if not folder.is_dir():
        raise BagReadError(folder, 'no such bag folder')
    storage_path, storage = _storage_file(folder)
    out = _default_out(folder) if out is None else Path(out)
    if out.exists():
        raise RecordError(out, 'exists already, not overwriting')
    if storage == 'mcap':  # checked before the new bag exists: a non-MCAP file leaves none
        with storage_path.open('rb') as stream:
            if stream.read(len(_MAGIC)) != _MAGIC:
                raise BagReadError(storage_path, 'not an MCAP file (bad magic)')
    scan = _recover_mcap if storage == 'mcap' else _recover_sqlite
    output = _Output(out, storage)
    try:
        early, closing, complete, lost = scan(storage_path, output)
    except BaseException:
        close_writer(output.writer, storage)
        raise
    custom = dict(early)
    custom.update(closing)  # written later: the summary given at close replaces the early one
    custom[KEY_RECOVERED_FROM] = str(folder)
    custom[KEY_RECOVERED_MESSAGES] = str(sum(output.counts.values()))
    try:
        for key, value in custom.items():
            output.writer.set_custom_data(str(key), str(value))
    finally:
        close_writer(output.writer, storage)
    return RecoverResult(source=str(folder), path=str(out), storage=storage,
                         message_counts=dict(output.counts), complete=complete, lost_bytes=lost,
                         custom_data=custom)


def _closing_custom_data(text):
    try:
        info = yaml.safe_load(text) or {}
        info = info.get('rosbag2_bagfile_information', info)
        return {str(k): str(v) for k, v in (info.get('custom_data') or {}).items()}
    except (yaml.YAMLError, AttributeError):
        return {}


def _records(data, start, end):
    """Yield ``(opcode, body)`` of the complete records in ``data[start:end]``, then the end."""
    pos = start
    while pos + 9 <= end:
        opcode = data[pos]
        length = int.from_bytes(data[pos + 1:pos + 9], 'little')
        if pos + 9 + length > end:
            break
        yield opcode, data[pos + 9:pos + 9 + length]
        pos += 9 + length
    yield None, pos


def _recover_mcap(storage_path, output):
    with storage_path.open('rb') as stream:
        size = os.fstat(stream.fileno()).st_size
        mapped = mmap.mmap(stream.fileno(), size, access=mmap.ACCESS_READ) if size else None
    try:
        return _scan_mcap(memoryview(mapped) if mapped is not None else memoryview(b''),
                          output)
    finally:
        if mapped is not None:
            mapped.close()


def _scan_mcap(data, output):
    schemas, channels = {}, {}
    early, closing = {}, {}
    complete = False
    end = len(data)
    pos = len(_MAGIC)

    def handle(opcode, body, nested):
        nonlocal complete
        stream = ReadDataStream(io.BytesIO(body))
        if opcode == _OP_SCHEMA:
            schema = Schema.read(stream)
            schemas[schema.id] = schema
        elif opcode == _OP_CHANNEL:
            channel = Channel.read(stream)
            if channel.id in channels:
                return
            channels[channel.id] = channel
            schema = schemas.get(channel.schema_id)
            if schema is None:
                return
            qos = parse_qos(channel.metadata.get('offered_qos_profiles', ''))
            output.add(channel.id, channel.topic, schema.name,
                       schema.data.decode('utf-8', 'replace'), schema.encoding, qos,
                       channel.message_encoding)
        elif opcode == _OP_MESSAGE:
            message = Message.read(stream, len(body))
            output.write(message.channel_id, message.log_time, message.data)
        elif opcode == _OP_METADATA and not nested:
            metadata = Metadata.read(stream)
            if metadata.name == EARLY_METADATA_NAME:
                early.clear()
                early.update(metadata.metadata)
            elif metadata.name == 'rosbag2':
                closing.update(_closing_custom_data(
                    metadata.metadata.get('serialized_metadata', '')))
        elif opcode == _OP_CHUNK and not nested:
            chunk = Chunk.read(stream)
            inner, size = get_chunk_data_stream(chunk)
            inner_data = inner.read(size) if size else b''
            for sub_op, sub_body in _records(inner_data, 0, len(inner_data)):
                if sub_op is None:
                    break
                handle(sub_op, sub_body, True)
        elif opcode in (_OP_FOOTER, _OP_DATA_END) and not nested:
            complete = True

    last = pos
    for opcode, body in _records(data, pos, end):
        if opcode is None:
            last = body
            break
        try:
            handle(opcode, bytes(body), False)
        except (WriterError, OSError) as err:
            raise RecordError(output.writer.path, f'cannot write the recovered bag: {err}') \
                from None
        except Exception:  # noqa: B902 - a damaged record: stop at the last good one
            break
        last += 9 + len(body)
    tail = end - last
    if complete:
        tail = 0  # the summary section and footer follow DataEnd
    return early, closing, complete, tail


def _recover_sqlite(storage_path, output):
    with tempfile.TemporaryDirectory(prefix='biped_gait_recover_') as tmp:
        copy = Path(tmp) / storage_path.name
        for suffix in ('', '-journal', '-wal', '-shm'):
            source = Path(str(storage_path) + suffix)
            if source.exists():
                shutil.copyfile(source, Path(str(copy) + suffix))
        try:
            conn = sqlite3.connect(f'file:{copy}', uri=True)
            try:
                return _read_sqlite(conn, output)
            finally:
                conn.close()
        except sqlite3.DatabaseError as err:
            raise BagReadError(storage_path, f'cannot read the sqlite3 bag: {err}') from None


def _read_sqlite(conn, output):
    tables = {row[0] for row in conn.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    if 'topics' not in tables or 'messages' not in tables:
        raise BagReadError(output.writer.path, 'not a rosbag2 sqlite3 file (no topics/messages)')
    defs = {}
    if 'message_definitions' in tables:
        for topic_type, encoding, text in conn.execute(
                'SELECT topic_type, encoding, encoded_message_definition '
                'FROM message_definitions'):
            defs[topic_type] = (text, encoding)
    for tid, name, msgtype, fmt, qos in conn.execute(
            'SELECT id, name, type, serialization_format, offered_qos_profiles FROM topics'):
        text, encoding = defs.get(msgtype, ('', 'ros2msg'))
        output.add(tid, name, msgtype, text, encoding, parse_qos(qos), fmt)
    for tid, stamp, data in conn.execute(
            'SELECT topic_id, timestamp, data FROM messages ORDER BY id'):
        output.write(tid, stamp, data)
    early, closing, complete = {}, {}, False
    if EARLY_TABLE in tables:
        early = dict(conn.execute(f'SELECT key, value FROM {EARLY_TABLE}'))
    if 'metadata' in tables:
        rows = list(conn.execute('SELECT metadata FROM metadata'))
        if rows:
            complete = True
            closing = _closing_custom_data(rows[-1][0])
    return early, closing, complete, 0
