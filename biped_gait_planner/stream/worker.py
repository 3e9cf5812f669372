"""A queue worked off by one named thread, with a count of the work still to do."""

import queue
import threading

from .. import threadnames


class Worker:
    """
    One daemon thread named ``name`` that hands each queued item to ``handle``.

    ``handle(item)`` runs on that thread; an exception is reported with
    ``logger.error('<what>: <exc>')`` and the thread goes on. :attr:`backlog` counts the items
    put with ``counted`` that are queued or being handled (thread-safe).
    """

    def __init__(self, name, handle, logger, what):
        self._handle = handle
        self._logger = logger
        self._what = what
        self._queue = queue.SimpleQueue()
        self._lock = threading.Lock()
        self._backlog = 0
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)
        self._thread.start()

    @property
    def backlog(self) -> int:
        """Return how many counted items are queued or being handled (any thread)."""
        with self._lock:
            return self._backlog

    def put(self, item, counted=True) -> None:
        """Run on any thread: queue ``item`` for the worker thread."""
        if counted:
            with self._lock:
                self._backlog += 1
        self._queue.put((item, counted))

    def stop(self, timeout_s: float) -> None:
        """Run on the shutting-down thread: handle what is queued, then end the thread."""
        self._queue.put(None)
        self._thread.join(timeout_s)

    def _loop(self):
        """Run on the worker thread."""
        threadnames.name_os_thread()
        while True:
            entry = self._queue.get()
            if entry is None:
                return
            item, counted = entry
            try:
                self._handle(item)
            except Exception as exc:  # noqa: B902 - report and go on
                self._logger.error(f'{self._what}: {exc!r}')
            finally:
                if counted:
                    with self._lock:
                        self._backlog -= 1
