"""
The streaming thread: absolute-deadline scheduling of precomputed samples.

This module does not import rclpy: the thread calls the owner's functions that fill, publish and
record the messages (the node's), so it can be tested on its own.

Design
------
A :class:`Segment` is one streamed walk: its plan, the stamp of its first sample and its rate.
Its samples are computed by vectorised ``plan.sample`` calls, in chunks of
:data:`CHUNK_SAMPLES` by a prefetch thread (the first when the segment is played or scheduled,
later ones seconds before they are needed; optionally a few head samples at once), so the
streaming thread only reads rows. Sample ``k`` is stamped
``start_ns + k / rate`` in exact integer nanoseconds; after the walk the final standing pose
keeps streaming on the same grid.

The :class:`Streamer` thread prepares the next sample (its owner fills the messages), sleeps until
shortly before its absolute deadline (computed from the walk start, never from the previous
wake-up, so there is no drift), spins on the clock to the deadline, publishes it, and counts
lateness. A late sample is published at once; no sample is ever skipped or sent twice. A segment
scheduled with :meth:`Streamer.schedule` takes over at its first stamp (a step boundary of the
running walk). The thread takes a lock only for a few field reads and writes; the planner never
holds it while planning.
"""

from collections import deque
import functools
import math
import os
import queue
import threading
import time
from typing import NamedTuple

import numpy as np

from .timing import fine_timer_slack, short_time_slice, spin_lead_ns
from .. import threadnames
from ..core.timegrid import grid_offset_ns, last_index_at_or_before, rate_fraction

CHUNK_SAMPLES = 4096
HEAD_SAMPLES = 256
LATENESS_WINDOW = 1 << 16
MAX_SLEEP_NS = 100_000_000
#: SCHED_FIFO priority of the process's other threads when the stream runs SCHED_FIFO.
HELPER_PRIORITY = 1
#: The longest the prefetch thread waits for its gate (the first chunk is needed soon).
PREFETCH_HOLD_S = 0.05


class Segment:
    """
    One streamed walk: a plan, its first stamp, its rate and its precomputed samples.

    Parameters
    ----------
    plan : WalkPlan
        The walk (``plan.sample`` and ``plan.duration_s`` are used).
    rate_hz : float
        Sampling rate of the stream.
    start_ns : int, optional
        Stamp of sample 0 (may be set later, before the segment is streamed).
    prefetch : bool
        Compute the first chunk now (True) or lazily; the streamer's prefetch thread computes
        the first chunks as soon as the segment is played or scheduled, and later ones one chunk
        ahead of the stream.
    head_samples : int
        With ``prefetch`` False: compute this many first samples now (cheap), so that the
        stream can start before the prefetch thread has computed the first chunk.

    """

    def __init__(self, plan, rate_hz, start_ns=None, prefetch=True, head_samples=0):
        self.plan = plan
        self.rate_hz = float(rate_hz)
        self.rate = rate_fraction(rate_hz)
        #: One sample period (ns): a sample published later than this after its deadline is
        #: late.
        self.period_ns = 1e9 / self.rate
        self.start_ns = start_ns
        duration_ns = int(round(plan.duration_s * 1e9))
        # Last sample index inside the walk; later samples repeat the final pose.
        self.last_walk_index = max(int(last_index_at_or_before(duration_ns, self.rate)), 0)
        self.num_walk_samples = self.last_walk_index + 1
        self._chunks = {}
        self._lock = threading.Lock()
        self._final_row = None
        self.recorder = None     # the owner's bag recorder of this walk (``write``), or None
        self.record_last_index = math.inf  # the owner's last sample to record (record.tail_s)
        self.templates = None    # the owner's message templates of this walk's samples
        self.info = None         # the owner's record of this walk (a WalkInfo)
        self._head = None
        if prefetch:
            self.prepare_chunk(0)
        elif head_samples > 0:
            stop = min(int(head_samples), self.num_walk_samples)
            self._head = self._rows_of(self.plan.sample(self.times_s(0, stop)))

    @property
    def final_row(self):
        """Return the row of the final standing pose (streamed after the walk)."""
        if self._final_row is None:
            final = self._rows_of(self.plan.sample(np.array([self.plan.duration_s])))
            self._final_row = tuple(tuple(rows[0].tolist()) for rows in final)
        return self._final_row

    @property
    def num_chunks(self) -> int:
        """Return the number of chunks that cover the walk."""
        return (self.num_walk_samples + CHUNK_SAMPLES - 1) // CHUNK_SAMPLES

    def stamp_ns(self, k: int) -> int:
        """Return the stamp of sample ``k``."""
        return self.start_ns + grid_offset_ns(k, self.rate)

    def time_s(self, k: int) -> float:
        """Return the walk time of sample ``k``."""
        return grid_offset_ns(k, self.rate) * 1e-9

    def times_s(self, first: int, stop: int) -> np.ndarray:
        """Return the walk times of samples ``first .. stop - 1`` (exact grid)."""
        return grid_offset_ns(np.arange(first, stop, dtype=np.int64), self.rate) * 1e-9

    @staticmethod
    def _rows_of(samples):
        # The sampled arrays themselves: a row becomes Python floats only when it is streamed
        # (Segment.row, before its deadline). Arrays of floats hold no objects for the garbage
        # collector to scan, and making them holds the GIL for no Python loop (tuples of the
        # rows of a chunk cost 30-70 ms of Python per 4096 samples, the stream waiting for the
        # GIL meanwhile).
        return (samples.position, samples.velocity, samples.joint_position,
                samples.joint_velocity, samples.joint_effort)

    def prepare_chunk(self, c: int) -> None:
        """Compute chunk ``c`` with one vectorised ``plan.sample`` call (idempotent)."""
        if c < 0 or c >= self.num_chunks or c in self._chunks:
            return
        first = c * CHUNK_SAMPLES
        stop = min(first + CHUNK_SAMPLES, self.num_walk_samples)
        rows = self._rows_of(self.plan.sample(self.times_s(first, stop)))
        if c == 0:
            _ = self.final_row  # computed here, off the streaming path
        with self._lock:
            self._chunks.setdefault(c, rows)
            if c == 0:
                self._head = None
            for old in [key for key in self._chunks if key < c - 2]:
                del self._chunks[old]

    def row(self, k: int):
        """Return (position, velocity, joint position, velocity, effort) lists of sample ``k``."""
        if k > self.last_walk_index:
            return self.final_row
        c, i = divmod(k, CHUNK_SAMPLES)
        rows = self._chunks.get(c)
        if rows is None:
            head = self._head
            if head is not None and k < len(head[0]):
                return tuple(values[k].tolist() for values in head)
            self.prepare_chunk(c)
            rows = self._chunks[c]
        return tuple(values[i].tolist() for values in rows)


class Position(NamedTuple):
    """Where the stream is: the walk streamed, its next sample, the walk waiting to take over."""

    active: 'Segment'   # None before the first walk
    next_k: int         # the index of the next sample of ``active`` to publish
    pending: 'Segment'  # the walk scheduled to take over at its boundary, or None
    running: bool       # False before the first walk and after stop()


class Stats:
    """Counters of the streaming thread (written by the thread only)."""

    def __init__(self):
        self.published = 0
        self.late = 0
        self.max_late_ns = 0
        self.lateness = np.zeros(LATENESS_WINDOW, dtype=np.int64)
        #: Whether each of the recent samples was late (published more than one period after
        #: its deadline, at its walk's rate).
        self.late_flags = np.zeros(LATENESS_WINDOW, dtype=bool)
        self.switches = 0

    def snapshot(self, recent: int = 0) -> dict:
        """
        Return the counters and lateness percentiles.

        ``p50/p99_late_ms`` cover the last :data:`LATENESS_WINDOW` samples; with ``recent`` > 0
        the ``recent_*`` figures cover only the last ``recent`` samples (e.g. 10 s).
        """
        published = self.published
        n = min(published, LATENESS_WINDOW)
        window = self.lateness[:n] if n else np.zeros(1, dtype=np.int64)
        out = {
            'published': published, 'late': self.late,
            'max_late_ms': self.max_late_ns * 1e-6,
            'p50_late_ms': float(np.percentile(window, 50)) * 1e-6,
            'p99_late_ms': float(np.percentile(window, 99)) * 1e-6,
            'window_max_late_ms': float(window.max()) * 1e-6,
            'switches': self.switches,
        }
        if recent > 0:
            m = min(int(recent), n)
            if m:
                idx = np.arange(published - m, published) % LATENESS_WINDOW
                last = self.lateness[idx]
            else:
                last = np.zeros(1, dtype=np.int64)
            out.update({'recent_samples': m,
                        'recent_late': int(np.count_nonzero(self.late_flags[idx])) if m else 0,
                        'recent_p50_late_ms': float(np.percentile(last, 50)) * 1e-6,
                        'recent_p99_late_ms': float(np.percentile(last, 99)) * 1e-6,
                        'recent_max_late_ms': float(last.max()) * 1e-6})
        return out


class Streamer:
    """
    A dedicated thread that publishes segments on absolute deadlines.

    Parameters
    ----------
    emit : callable
        ``emit(segment, k, stamp_ns)``: fill, publish and record sample ``k`` (called at its
        deadline); not used when ``prepare`` is given.
    realtime_priority : int
        0 = normal scheduling; 1-99 = SCHED_FIFO priority of this thread (see :meth:`shield`
        for the owner's other threads).
    on_switch : callable, optional
        ``on_switch(old, new)`` called from the thread when a takeover happens (must not block).
    setscheduler, getscheduler : callable
        ``os.sched_setscheduler`` / ``os.sched_getscheduler`` (injectable for tests).
    logger : object, optional
        Has ``warning(str)`` and ``info(str)``.
    prefetch_gate : threading.Event, optional
        The prefetch thread computes a chunk only while this is set (or after
        :data:`PREFETCH_HOLD_S`): the owner clears it while latency-critical work runs.
    prepare : callable, optional
        ``prepare(segment, k, stamp_ns)`` returns the call (no arguments) that publishes and
        records sample ``k``: the thread prepares a sample before it waits for the deadline
        (filling messages is then off the deadline's path), and makes that call at it.

    """

    def __init__(self, emit, realtime_priority=0, on_switch=None,
                 setscheduler=None, getscheduler=None, logger=None, prefetch_gate=None,
                 prepare=None):
        # Without prepare: emit(segment, k, stamp_ns) itself, at the deadline.
        self._prepare = prepare or functools.partial(functools.partial, emit)
        self._on_switch = on_switch
        self.realtime_priority = int(realtime_priority)
        self._setscheduler = setscheduler or getattr(os, 'sched_setscheduler', None)
        self._getscheduler = getscheduler or getattr(os, 'sched_getscheduler', None)
        self._logger = logger
        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)
        self._active = None
        self._next_k = 0
        self._pending = None
        self._running = False
        self._shutdown = False
        self._generation = 0
        self.stats = Stats()
        self.rt_status = 'off (stream.realtime_priority = 0)'
        self.rt_applied = False
        self.native_id = None
        self._ready = threading.Event()
        self._mono_minus_wall = time.monotonic_ns() - time.time_ns()
        self._prefetch_queue = queue.SimpleQueue()
        self._prefetch_gate = prefetch_gate
        self._errors = deque(maxlen=10)
        self._thread = threading.Thread(target=self._run, name=threadnames.STREAM, daemon=True)
        self._prefetcher = threading.Thread(target=self._prefetch_loop,
                                            name=threadnames.PREFETCH, daemon=True)

    # ----------------------------------------------------------------- control (any thread)
    def start(self) -> None:
        """Start the streaming and prefetch threads and wait until the policy is set."""
        self._prefetcher.start()
        self._thread.start()
        self._ready.wait(5.0)

    def play(self, segment, k0=0) -> None:
        """Stream ``segment`` from sample ``k0`` (replaces whatever streams, drops pending)."""
        with self._lock:
            self._active = segment
            self._next_k = k0
            self._pending = None
            self._prefetch_queue.put((segment, k0 // CHUNK_SAMPLES))
            self._prefetch_queue.put((segment, k0 // CHUNK_SAMPLES + 1))
            self._running = True
            self._generation += 1
            self._wake.notify_all()

    def schedule(self, segment, replaces=None) -> bool:
        """
        Let ``segment`` take over at its first stamp, in place of the pending ``replaces``.

        Returns False, and changes nothing, if that stamp has passed or if the segment waiting
        to take over is not ``replaces`` (None: none may wait), e.g. because it has started.
        """
        with self._lock:
            if not self._running or self._active is None or self._pending is not replaces:
                return False
            if self._active.stamp_ns(self._next_k) > segment.start_ns:
                return False
            self._pending = segment
            self._prefetch_queue.put((segment, 0))
            self._prefetch_queue.put((segment, 1))
            self._generation += 1
            return True

    def stop(self):
        """Stop streaming; return ``(segment, next_k, pending)`` where it stopped."""
        with self._lock:
            result = (self._active, self._next_k, self._pending)
            self._running = False
            self._pending = None
            self._generation += 1
            self._wake.notify_all()
            return result

    def position(self) -> 'Position':
        """Return where the stream is: (active, next_k, pending, running)."""
        with self._lock:
            return Position(self._active, self._next_k, self._pending, self._running)

    def shutdown(self, timeout=2.0) -> None:
        """Stop the threads and wait for them."""
        with self._lock:
            self._shutdown = True
            self._running = False
            self._wake.notify_all()
        self._prefetch_queue.put(None)
        if self._thread.is_alive():
            self._thread.join(timeout)
        if self._prefetcher.is_alive():
            self._prefetcher.join(timeout)

    def policy_is_fifo(self) -> bool:
        """Return True if the streaming thread runs with SCHED_FIFO (queried now)."""
        if self.native_id is None or self._getscheduler is None:
            return False
        try:
            return self._getscheduler(self.native_id) == getattr(os, 'SCHED_FIFO', -1)
        except OSError:
            return False

    def shield(self) -> int:
        """
        Give every other thread of this process SCHED_FIFO priority 1; return how many.

        Only when the stream itself runs SCHED_FIFO. A thread that holds the GIL while ordinary
        processes preempt it would make the stream wait for the GIL for a whole time slice
        (priority inversion: measured up to 12 ms with both cores busy). At the lowest real-time
        priority no ordinary process preempts them, and the stream still preempts them all.
        Threads started later (executor workers, bag writers) inherit it from their creator.
        They all sleep when idle, so they do not starve the machine.
        """
        if not self.rt_applied:
            return 0
        shielded = 0
        for name in os.listdir('/proc/self/task'):
            tid = int(name)
            if tid == self.native_id:
                continue
            try:
                self._setscheduler(tid, os.SCHED_FIFO, os.sched_param(HELPER_PRIORITY))
            except (PermissionError, OSError):
                continue
            shielded += 1
        return shielded

    def mono_ns_of_stamp(self, stamp_ns: int) -> int:
        """Return the monotonic-clock deadline of a stamp (system clock)."""
        return stamp_ns + self._mono_minus_wall

    # ----------------------------------------------------------------- the thread
    def _apply_priority(self) -> None:
        self.native_id = threading.get_native_id()
        # Woken on time by the kernel (see .timing): before SCHED_FIFO, which replaces the
        # fair scheduler's slice.
        fine_timer_slack()
        short_time_slice()
        if self.realtime_priority <= 0:
            return
        prio = self.realtime_priority
        try:
            if self._setscheduler is None:
                raise OSError('os.sched_setscheduler is not available on this platform')
            self._setscheduler(self.native_id, os.SCHED_FIFO, os.sched_param(prio))
        except (PermissionError, OSError) as exc:
            self.rt_status = (f'refused ({exc}); streaming at normal priority')
            if self._logger is not None:
                self._logger.warning(
                    f'stream.realtime_priority = {prio}: SCHED_FIFO was refused ({exc}); '
                    'streaming at normal priority. To allow it, give the user an rtprio limit '
                    f'>= {prio} (e.g. "@realtime - rtprio 99" in /etc/security/limits.conf), '
                    'or the capability CAP_SYS_NICE, and make sure the real-time budget '
                    '/proc/sys/kernel/sched_rt_runtime_us is not 0 (in containers: run with '
                    '--cap-add=SYS_NICE and --ulimit rtprio=99).')
            return
        self.rt_applied = True
        self.rt_status = f'SCHED_FIFO priority {prio}'
        if self._logger is not None:
            self._logger.info(f'streaming thread runs with SCHED_FIFO priority {prio}')

    def _run(self) -> None:
        threadnames.name_os_thread()
        self._apply_priority()
        self._ready.set()
        mono = time.monotonic_ns
        stats = self.stats
        while True:
            with self._lock:
                while not self._running and not self._shutdown:
                    self._wake.wait()
                if self._shutdown:
                    return
                generation = self._generation
                segment, k = self._active, self._next_k
                stamp = segment.stamp_ns(k)
                pending = self._pending
                takeover = pending is not None and stamp >= pending.start_ns
                if takeover:
                    segment, k, stamp = pending, 0, pending.start_ns
            deadline = stamp + self._mono_minus_wall
            # Packed before the wait: at the deadline only the publish calls remain.
            try:
                send = self._prepare(segment, k, stamp)
            except Exception as exc:  # noqa: B902 - the stream must survive a bad sample
                self._errors.append(repr(exc))
                send = None
            if not self._wait_until(deadline, generation, segment.period_ns):
                continue
            with self._lock:
                if self._shutdown:
                    return
                if self._generation != generation:
                    continue
                old = self._active
                if takeover:
                    self._active = segment
                    self._pending = None
                self._next_k = k + 1
            if takeover:
                stats.switches += 1
                if self._on_switch is not None:
                    try:
                        self._on_switch(old, segment)
                    except Exception as exc:  # noqa: B902 - the stream must go on
                        self._errors.append(repr(exc))
            if k % CHUNK_SAMPLES == 0:
                self._prefetch_queue.put((segment, k // CHUNK_SAMPLES + 1))
            try:
                if send is not None:
                    send()
            except Exception as exc:  # noqa: B902 - the stream must survive a bad publish
                self._errors.append(repr(exc))
            # Lateness once the sample is published (and handed to the bag): what a
            # subscriber can see, not when the thread woke.
            late = mono() - deadline
            if late < 0:
                late = 0
            slot = stats.published % LATENESS_WINDOW
            stats.lateness[slot] = late
            stats.late_flags[slot] = is_late = late > segment.period_ns
            stats.published += 1
            if is_late:
                stats.late += 1
            if late > stats.max_late_ns:
                stats.max_late_ns = late

    def _wait_until(self, deadline_ns: int, generation: int, period_ns: float) -> bool:
        """
        Return at the monotonic ``deadline_ns``; False if the stream changed meanwhile.

        The thread sleeps (the GIL released) until :func:`~.timing.spin_lead_ns` before the
        deadline, then spins on the clock: a sleeping thread wakes 0.1-0.16 ms after the time
        it asked for (this 2-core VM, idle; measured), a spinning one within microseconds, its
        core awake and the GIL mostly its own for the publish that follows.
        """
        mono = time.monotonic_ns
        lead_ns = spin_lead_ns(period_ns)
        while True:
            remaining = deadline_ns - mono() - lead_ns
            if remaining <= 0:
                break
            if remaining <= MAX_SLEEP_NS:
                time.sleep(remaining * 1e-9)
                continue
            time.sleep(MAX_SLEEP_NS * 1e-9 / 2)
            if self._generation != generation:
                return False
        while mono() < deadline_ns:
            pass
        return True

    def _prefetch_loop(self) -> None:
        threadnames.name_os_thread()
        self._ready.wait(5.0)
        while True:
            item = self._prefetch_queue.get()
            if item is None:
                return
            segment, chunk = item
            if self._prefetch_gate is not None:
                self._prefetch_gate.wait(PREFETCH_HOLD_S)
            try:
                segment.prepare_chunk(chunk)
            except Exception as exc:  # noqa: B902 - reported, the thread goes on
                self._errors.append(repr(exc))

    @property
    def errors(self):
        """Return the last errors raised by emit or the prefetcher."""
        return list(self._errors)
