"""
The work done after a ~/plan answer, on one thread of its own: the finisher.

A ~/plan answer carries only the hip path; the plan topics, the bag's opening and copies, the
continuity figures and some log lines follow on the finisher thread. Python threads share one
GIL, so the finisher (and the streamer's prefetch) first wait until no answer is being
computed or sent: :class:`AnswerGate`.
"""

import contextlib
import threading

from .worker import Worker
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

    @contextlib.contextmanager
    def opened(self):
        """
        Open the gate for the calling answer while it waits for another process (a context).

        The answer holds no GIL while the worker process plans: the finisher and the prefetch
        may run meanwhile. Does nothing on a thread that does not hold the gate.
        """
        holding = getattr(self._local, 'holding', False)
        if holding:
            self.ends()
        try:
            yield
        finally:
            if holding:
                self.begins()

    def wait(self, limit_s: float = 0.25) -> None:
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
        self._worker = Worker(threadnames.FINISHER, self._run, logger, 'plan finisher')

    @property
    def backlog(self) -> int:
        """Return how many submitted items are queued or running (any thread)."""
        return self._worker.backlog

    def submit(self, func, *args) -> None:
        """
        Run on any thread: queue ``func(*args)``, counted in :attr:`backlog`.

        ``func`` calls ``gate.wait()`` itself before its heavy part, after it has checked
        whether it still has anything to do: under a flood of requests, the work of walks
        replaced before they started is dropped at once, not after the answers in progress.
        """
        self._worker.put((func, args, False))

    def later(self, func, *args) -> None:
        """Run on any thread: queue ``func(*args)`` (e.g. a log line), not counted."""
        self._worker.put((func, args, True), counted=False)

    def stop(self, timeout_s: float = 30.0) -> None:
        """Run on the shutting-down thread: finish what is queued, then end the thread."""
        self._worker.stop(timeout_s)

    def _run(self, item):
        """Run on the finisher thread: one item (a log line once no answer is in progress)."""
        func, args, wait = item
        if wait:
            self.gate.wait()
        func(*args)
