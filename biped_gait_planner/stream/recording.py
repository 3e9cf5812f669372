"""
The bags of the streamed walks: opened off the service's path, closed by the closer thread.

A walk gets a :class:`PendingBag` when it is planned (it keeps every message); the finisher
opens the real :class:`BagRecorder` and attaches it. The stream hands a walk's bag over when
the walk is replaced, stopped, or ``record.tail_s`` after it stands (:meth:`Recording.retire`);
the closer thread closes it, so neither the stream nor a service waits for the disk.
"""

import json
import os
import shutil
import tempfile
import threading

import numpy as np
import yaml

from .worker import Worker
from .. import threadnames
from ..bag.keys import KEY_PARAMS, KEY_RATE, KEY_REQUEST, KEY_SUMMARY, KEY_WALK, KEY_WALK_START
from ..bag.recorder import BagRecorder, RecordError


def unwritable(directory):
    """Return why bags cannot be written in ``directory`` (made if missing), else None."""
    try:
        os.makedirs(directory, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=directory, prefix='.probe'):
            pass
    except OSError as exc:
        return exc.strerror or str(exc)
    return None


class Recording:
    """
    The bag lifecycle of the node's walks, and its closer thread.

    Parameters
    ----------
    directory : str
        The folder of the bags (``record.directory``, checked writable).
    max_bag_bytes : int or None
        ``record.max_bag_bytes`` (None: no limit).
    topics : dict
        Name -> (topic, message type, QosSpec) of everything the node publishes and records.
    node_values : dict
        The node-only parameters, stored in every bag with the others.
    prefix : str
        The bag folders' name prefix (the node's name).
    logger
        Has ``info`` and ``error``.
    finisher : Finisher
        Opens the bags after the answer in progress.

    Counters and the status are shared by the threads under one lock.

    """

    def __init__(self, directory, max_bag_bytes, topics, node_values, prefix, logger, finisher):
        self.directory = directory
        self._max_bag_bytes = max_bag_bytes
        self._topics = topics
        self._node_values = dict(node_values)
        self._prefix = prefix
        self._logger = logger
        self._finisher = finisher
        self._lock = threading.Lock()      # the counters, the status and the bag list
        self._errors = 0
        self._dropped = 0
        self._status = 'idle'
        self._retire_lock = threading.Lock()
        self._closer = Worker(threadnames.CLOSER, self._close_item, logger, 'bag closer')

    # -- figures (any thread) --------------------------------------------------------------
    @property
    def status(self) -> str:
        """Return what recording does now, e.g. ``recording walk 3 to <folder>``."""
        with self._lock:
            return self._status

    @property
    def errors(self) -> int:
        """Return how many bags failed to open, close or record to the end."""
        with self._lock:
            return self._errors

    @property
    def closing_backlog(self) -> int:
        """Return how many bags wait for the closer."""
        return self._closer.backlog

    def dropped(self, active=None) -> int:
        """Return the messages dropped by closed bags and by ``active``'s bag."""
        rec = getattr(active, 'recorder', None) if active is not None else None
        live = int(getattr(rec, 'dropped', 0) or 0) if rec is not None else 0
        with self._lock:
            return self._dropped + live

    def _count_error(self, status):
        with self._lock:
            self._errors += 1
            self._status = status

    # -- lifecycle -------------------------------------------------------------------------
    def open_bag(self, seg, first_k=0) -> None:
        """
        Run under the session's lock: give ``seg`` a bag, a stand-in now, the real one soon.

        No bag (``seg.recorder`` None) when recording is off, or when the walk streams from
        sample ``first_k`` on and that is past its ``record.tail_s`` (a stopped walk resumed
        while it stands).
        """
        seg.recorder = None
        if not seg.info.record or first_k > seg.record_last_index:
            return
        slot = PendingBag()
        seg.recorder = slot
        self._finisher.submit(self._open, seg, slot, seg.start_ns)

    def _open(self, seg, slot, start_ns):
        """Run on the finisher thread: open the real recorder and attach it to ``slot``."""
        if slot.cancelled or seg.info.discarded:
            slot.cancel()
            return
        self._finisher.gate.wait()
        walk = seg.info.walk
        try:
            rec = BagRecorder(self.directory, storage=seg.info.params.record.storage,
                              custom_data=self._custom_data(seg, start_ns),
                              max_bag_bytes=self._max_bag_bytes, prefix=self._prefix, walk=walk,
                              on_error=lambda err: self._on_record_error(walk, err))
            for topic, msgtype, qos in self._topics.values():
                rec.add_topic(topic, msgtype, qos)
        except Exception as exc:  # noqa: B902 - whatever failed, the slot must not wait for it
            self._count_error(f'error: {exc}')
            self._logger.error(f'cannot record walk {walk}: {exc}; streaming goes on')
            slot.fail()
            return
        if not slot.attach(rec):  # discarded meanwhile
            close_and_remove(rec)
            return
        path = getattr(rec, 'path', None)
        with self._lock:
            self._status = f'recording walk {walk}' + (f' to {path}' if path else '')
        if path is not None:
            self._logger.info(f'walk {walk}: recording to {path}')

    def _on_record_error(self, walk, err):
        """Run in a bag writer thread when recording stops early (disk full, size limit)."""
        self._count_error(f'error: walk {walk}: {err}')
        self._logger.error(f'recording of walk {walk} stopped: {err}; streaming goes on')

    def _custom_data(self, seg, start_ns) -> dict:
        """Return the bag's custom data: the request that re-plans it, every parameter, ..."""
        plan = seg.plan
        return {
            KEY_PARAMS: seg.info.params.to_yaml(extra=self._node_values),
            KEY_REQUEST: yaml.safe_dump(plan.request, sort_keys=False),
            KEY_WALK_START: str(start_ns),
            KEY_RATE: repr(seg.rate_hz),
            KEY_SUMMARY: json.dumps(_jsonable(plan.summary)),
            KEY_WALK: str(seg.info.walk),
        }

    def retire(self, seg, reason) -> None:
        """
        Run on the streaming thread (tail, takeover) or an executor thread (~/stop).

        Hand ``seg``'s bag to the closer; the first of two callers closes it.
        """
        with self._retire_lock:
            rec, seg.recorder = seg.recorder, None
        if rec is not None:
            self._queue_close(rec, seg, reason, False)

    def discard(self, seg, reason) -> None:
        """Run under the session's lock: a walk never streamed, its bag removed."""
        seg.info.discarded = reason  # never streamed: the finisher skips it
        rec, seg.recorder = seg.recorder, None
        if isinstance(rec, PendingBag):
            rec = rec.cancel()  # None: never opened, and now it will not be
        if rec is None:
            return
        # Closing costs tens of milliseconds (metadata YAML): off the service's thread.
        self._queue_close(rec, seg, reason, True)

    def _queue_close(self, rec, seg, reason, remove):
        self._closer.put((rec, seg, reason, remove))

    def stop(self, segments) -> None:
        """Run on the shutting-down thread: end the closer, then close ``segments``' bags."""
        self._closer.stop(10.0)
        for seg, reason in segments:
            if seg is not None and seg.recorder is not None:
                rec, seg.recorder = seg.recorder, None
                self._close(rec, seg, reason)

    def _close_item(self, item):
        """Run on the closer thread: close a bag (and remove it when discarded)."""
        rec, segment, reason, remove = item
        if remove:
            close_and_remove(rec, reason)
        else:
            self._close(rec, segment, reason)

    def _close(self, rec, segment, reason):
        """Run on the closer thread (or at shutdown): close a walk's bag with its summary."""
        walk = segment.info.walk
        summary = dict(segment.plan.summary)
        summary.update({'walk': walk, 'ended': reason})
        if isinstance(rec, PendingBag) and not rec.wait_open():
            return  # never opened: reported when opening failed
        try:
            info = rec.close(summary=summary)
        except Exception as exc:  # noqa: B902 - report and go on
            self._count_error(f'error: walk {walk}: {exc}')
            self._logger.error(f'closing bag of walk {walk}: {exc}')
            return
        dropped = int(getattr(info, 'dropped', 0) or 0)
        error = getattr(info, 'error', None)
        with self._lock:
            self._dropped += dropped
            self._status = (f'error: walk {walk}: {error}' if error
                            else f'closed walk {walk} ({reason})')
        self._logger.info(
            f'bag of walk {walk} closed ({reason}): {getattr(info, "path", "?")}'
            f' {getattr(info, "message_counts", "?")}, dropped {dropped}')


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


class PendingBag:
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


def close_and_remove(rec, reason='discarded'):
    """Close a recorder and delete its bag folder; return the folder (str) or None."""
    try:
        rec.close(summary={'ended': reason})
    except Exception:  # noqa: B902
        pass
    path = getattr(rec, 'path', None)
    if path and os.path.isdir(str(path)):
        shutil.rmtree(str(path), ignore_errors=True)
    return str(path) if path else None
