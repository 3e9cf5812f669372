"""
The work done after a ~/plan answer, on one thread of its own: the finisher.

A ~/plan answer carries only the hip path; the plan topics, the bag's opening and copies, the
continuity figures and some log lines follow on the finisher thread. Python threads share one
GIL, so the finisher (and the streamer's prefetch) first wait until no answer is being
computed or sent: :class:`AnswerGate`.
"""

import queue
import threading

from .. import threadnames


class AnswerGate:
    """
    Open while no ~/plan answer is being computed or sent (thread-safe).

    The executor thread of an answer calls :meth:`begins` once it plans, and :meth:`ends`
    once the response is sent; other threads :meth:`wait` for the gate to open.
    """

    def __init__(self):
        self.quiet = threading.Event()   # set: no answer in progress
        self.quiet.set()
        self._lock = threading.Lock()
        self._local = threading.local()
        self._answering = 0

    def begins(self) -> None:
        """Run on an executor thread: its answer is a planned one, others wait (idempotent)."""
        if getattr(self._local, 'holding', False):
            return
        self._local.holding = True
        with self._lock:
            self._answering += 1
            self.quiet.clear()

    def ends(self) -> None:
        """Run on the executor thread of :meth:`begins`: its answer is sent (idempotent)."""
        if not getattr(self._local, 'holding', False):
            return
        self._local.holding = False
        with self._lock:
            self._answering -= 1
            if not self._answering:
                self.quiet.set()

    def wait(self, limit_s: float = 1.0) -> None:
        """Let an answer in progress go first, at most ``limit_s``."""
        self.quiet.wait(limit_s)


class Finisher:
    """
    A queue of work run on the finisher thread, each item after the answer in progress.

    ``logger`` reports an item that raised (the thread goes on). :attr:`backlog` counts the
    items given with :meth:`submit` that are queued or running.
    """

    def __init__(self, gate: AnswerGate, logger):
        self.gate = gate
        self._logger = logger
        self._queue = queue.SimpleQueue()
        self._lock = threading.Lock()
        self._backlog = 0
        self._thread = threading.Thread(target=self._loop, name=threadnames.FINISHER,
                                        daemon=True)
        self._thread.start()

    @property
    def backlog(self) -> int:
        """Return how many submitted items are queued or running (any thread)."""
        with self._lock:
            return self._backlog

    def submit(self, func, *args) -> None:
        """Run on any thread: queue ``func(*args)``, counted in :attr:`backlog`."""
        with self._lock:
            self._backlog += 1
        self._queue.put((func, args, True))

    def later(self, func, *args) -> None:
        """Run on any thread: queue ``func(*args)`` (e.g. a log line), not counted."""
        self._queue.put((func, args, False))

    def stop(self, timeout_s: float = 30.0) -> None:
        """Run on the shutting-down thread: finish what is queued, then end the thread."""
        self._queue.put(None)
        self._thread.join(timeout_s)

    def _loop(self):
        """Run on the finisher thread."""
        threadnames.name_os_thread()
        while True:
            item = self._queue.get()
            if item is None:
                return
            func, args, counted = item
            self.gate.wait()
            try:
                func(*args)
            except Exception as exc:  # noqa: B902 - report and go on
                self._logger.error(f'plan finisher: {exc!r}')
            finally:
                if counted:
                    with self._lock:
                        self._backlog -= 1
