"""
What the recorder does inside rosbags' storage plugins (MCAP and sqlite3), and recover with it.

- Early custom data: the custom data given to the recorder are written when the bag is created
  (an MCAP metadata record named :data:`EARLY_METADATA_NAME` in the data section, or the table
  :data:`EARLY_TABLE` in the sqlite3 file), so that a bag salvaged after a crash keeps them.
- The periodic flush: the current MCAP chunk is closed and the file flushed, or the sqlite3
  transaction committed (:func:`flush_storage`).
- One sqlite3 connection for two threads (:func:`share_sqlite_connection`).
- The bag's ``ros_distro`` is :data:`ROS_DISTRO` (``jazzy``, the distribution whose message
  types the bag holds), in ``metadata.yaml``, in the metadata record of the MCAP file and in the
  sqlite3 ``schema`` and ``metadata`` tables. rosbags' Writer always writes ``rosbags`` there
  and has no option for it: :func:`close_writer` rewrites the metadata text that the Writer
  hands to its storage, and replaces ``metadata.yaml`` atomically after the Writer has written
  it (a bag killed in between is complete, with the Writer's ``ros_distro``).
"""

import io
import os
from pathlib import Path
import sqlite3

from rosbags.rosbag2.storage_mcap import write_record, write_string, write_uint32
import yaml

EARLY_METADATA_NAME = 'biped_gait_planner'
EARLY_TABLE = 'biped_gait_planner_custom_data'
#: The ``ros_distro`` of every bag: its message definitions are ROS 2 Jazzy's.
ROS_DISTRO = 'jazzy'
_MCAP_METADATA_OPCODE = 0x0C


def share_sqlite_connection(storage):
    """
    Reopen the sqlite3 database of a rosbags storage for use from any thread.

    rosbags opens the database for the creating thread only; the recorder's writer thread uses
    it too (the caller serialises every use with a lock).
    """
    storage.conn.commit()
    storage.conn.close()
    storage.conn = sqlite3.connect(f'file:{storage.path}', uri=True, check_same_thread=False)
    storage.cursor = storage.conn.cursor()


def write_early_custom_data(storage, storage_name, custom):
    """
    Write ``custom`` (key -> str) into an open bag's storage file at once.

    ``storage_name`` is ``'mcap'`` or ``'sqlite3'``; recover reads the data back from a bag
    whose writer died.
    """
    if storage_name == 'mcap':
        rec = io.BytesIO()
        write_string(rec, EARLY_METADATA_NAME)
        sub = io.BytesIO()
        for key, value in custom.items():
            write_string(sub, key)
            write_string(sub, value)
        write_uint32(rec, sub.tell())
        rec.write(sub.getbuffer())
        write_record(storage.bio, _MCAP_METADATA_OPCODE, rec)
        storage.bio.flush()
    else:
        storage.cursor.execute(f'CREATE TABLE IF NOT EXISTS {EARLY_TABLE}'
                               '(key TEXT PRIMARY KEY, value TEXT NOT NULL)')
        storage.cursor.executemany(f'INSERT OR REPLACE INTO {EARLY_TABLE} VALUES(?, ?)',
                                   list(custom.items()))
        storage.conn.commit()


def flush_storage(storage, storage_name):
    """Make what was written durable: close the MCAP chunk and flush, or commit (sqlite3)."""
    if storage_name == 'mcap':
        if storage.chunk.msgs:
            storage.close_chunk()
        storage.bio.flush()
    else:
        storage.conn.commit()


def _with_ros_distro(metadata_text):
    """Return the YAML of a ``rosbag2_bagfile_information`` mapping with our ``ros_distro``."""
    info = yaml.safe_load(metadata_text)
    info['ros_distro'] = ROS_DISTRO
    return yaml.safe_dump(info, sort_keys=False, default_flow_style=False).strip()


def close_writer(writer, storage_name):
    """
    Close a rosbags Writer; the bag's ``ros_distro`` is :data:`ROS_DISTRO` everywhere.

    ``storage_name`` is ``'mcap'`` or ``'sqlite3'``.

    The storage gets the metadata text with it (MCAP metadata record, sqlite3 tables), then
    ``metadata.yaml`` is replaced atomically (a temporary file renamed over it).
    """
    storage = writer.storage
    close_storage = storage.close

    def close(version, metadata_text):
        if storage_name == 'sqlite3':
            storage.cursor.execute('UPDATE schema SET ros_distro = ?', (ROS_DISTRO,))
        close_storage(version, _with_ros_distro(metadata_text))
    storage.close = close
    writer.close()
    path = Path(writer.metapath)
    document = yaml.safe_load(path.read_text('utf8'))
    document['rosbag2_bagfile_information']['ros_distro'] = ROS_DISTRO
    tmp = path.with_name(f'.{path.name}.tmp')
    try:
        with open(tmp, 'w', encoding='utf8') as out:
            yaml.safe_dump(document, out, sort_keys=False, default_flow_style=False)
            out.flush()
            os.fsync(out.fileno())
        os.replace(tmp, path)
    finally:
        if os.path.lexists(tmp):
            os.unlink(tmp)
