"""
Planning in a worker process, off the streaming process's GIL.

A walk is planned by :func:`~..core.planner.plan_walk`: about 15 ms of numpy and scipy for 10
steps on an idle core. Inside the node it shares one interpreter lock with the 1 kHz stream,
the bag writer and the prefetch, and took about 160 ms there. :class:`PlanWorker` plans in a
process of its own, started with the node (``spawn``: nothing of the node's threads or DDS
state is inherited), and falls back to planning in the calling process while that process is
starting or after it died (it is started again). Plans and the core's errors cross by pickle;
the results are the same as planning in the calling process, bit for bit.
"""

from concurrent.futures import BrokenExecutor, ProcessPoolExecutor
import contextlib
import ctypes
import multiprocessing
import os
import signal
import sys
import threading

from ..core import kernels
from ..core.params import GaitParams
from ..core.planner import plan_walk

#: Linux prctl option: the signal a process gets when its parent dies.
_PR_SET_PDEATHSIG = 1
#: Worker processes: plans, and the finisher's one job at a time (:meth:`PlanWorker.run`),
#: so a plan never waits behind a long walk's trajectory points.
WORKERS = 2


def _init_worker(parent_pid) -> None:
    """
    Prepare the worker process (it runs in the worker).

    Ctrl-C in a terminal reaches the whole process group: the node stops its worker itself.
    The worker ends with the node even when the node is killed (Linux: PR_SET_PDEATHSIG; if
    the node died before that was set, at once). The compiled loops are loaded and a first
    plan warms the core's caches.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):  # not Linux
        pass
    if os.getppid() != parent_pid:
        os._exit(0)  # orphaned while starting: the pool's queue would never end it
    kernels.warm_up()
    plan_walk(GaitParams())


@contextlib.contextmanager
def _without_main_script():
    """
    Start processes without the main script (a context, on the starting thread).

    ``spawn`` runs the parent's ``__main__`` again in each child: for ``gait_planner`` that
    imports rclpy and the node, a second or more, for nothing the worker needs.
    """
    main = sys.modules.get('__main__')
    saved = {key: main.__dict__[key] for key in ('__file__', '__spec__')
             if main is not None and key in main.__dict__}
    for key in saved:
        setattr(main, key, None) if key == '__spec__' else delattr(main, key)
    try:
        yield
    finally:
        for key, value in saved.items():
            setattr(main, key, value)


def _plan_with_figures(params, **request):
    """
    Plan a walk and compute its figures (it runs in the worker).

    The figures (stability, summary) are made from the feasibility check's samples, which
    then need not cross to the node: a third of the bytes to unpickle there.
    """
    plan = plan_walk(params, **request)
    plan.summary  # noqa: B018 - computed here, in the worker
    return plan


def _ready() -> bool:
    """Return True (in the worker, once :func:`_init_worker` has run)."""
    return True


class PlanWorker:
    """
    Plan walks in one worker process; in the calling thread while it is not ready.

    Parameters
    ----------
    logger : object, optional
        Has ``info`` and ``warning``: the worker's start and restarts are logged.
    enabled : bool
        False: always plan in the calling process (no worker is started).
    waiting : callable, optional
        Returns a context manager entered while the calling thread waits for the worker
        (the node's :meth:`~.finisher.AnswerGate.opened`: other threads may use the GIL).

    """

    def __init__(self, logger=None, enabled=True, waiting=None):
        # This process plans until the worker is ready, and samples plans for its stream:
        # its compiled loops are loaded now, before a stream starts (the load holds the GIL).
        kernels.warm_up()
        self._logger = logger
        self._enabled = enabled
        self._waiting = waiting or contextlib.nullcontext
        self._lock = threading.Lock()
        self._pool = None
        self._ready = threading.Event()
        self.restarts = 0
        self.local_plans = 0
        self.worker_plans = 0
        if enabled:
            self._start()

    def _start(self) -> None:
        """Start the worker process; :attr:`ready` is set once it has planned its first walk."""
        self._ready.clear()
        pool = ProcessPoolExecutor(max_workers=WORKERS,
                                   mp_context=multiprocessing.get_context('spawn'),
                                   initializer=_init_worker, initargs=(os.getpid(),))
        self._pool = pool
        # One call each: the pool starts its processes on demand, all of them now.
        with _without_main_script():
            for _ in range(WORKERS):
                pool.submit(_ready).add_done_callback(lambda f: self._on_probe(pool, f))

    def _on_probe(self, pool, future) -> None:
        """Run on the pool's thread: the worker answered its first call (or died)."""
        if future.cancelled() or future.exception() is not None:
            return
        if pool is self._pool and not self._ready.is_set():
            self._ready.set()
            if self._logger is not None:
                self._logger.info('planning in a worker process (off the GIL of the stream)')

    @property
    def ready(self) -> bool:
        """Return True when plans go to the worker process."""
        return self._ready.is_set()

    @property
    def pids(self) -> list:
        """Return the worker processes' ids (none before they started or after close)."""
        return sorted(getattr(self._pool, '_processes', None) or {})

    def wait_ready(self, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` for the worker process; return whether it is ready."""
        return self._ready.wait(timeout_s)

    def plan(self, params, **request):
        """
        Plan a walk: :func:`plan_walk` ``(params, **request)``, in the worker when ready.

        Raises what :func:`plan_walk` raises. A worker that died is started again and this
        walk is planned in the calling process.
        """
        plan, remote = self._call(_plan_with_figures, params, **request)
        if remote:
            self.worker_plans += 1
        else:
            self.local_plans += 1
        return plan

    def run(self, func, *args):
        """
        Return ``func(*args)``, computed in a worker process when ready (here otherwise).

        For the core's heavy work after an answer (a long walk's trajectory points): the
        calling thread waits without the GIL. ``func`` and its arguments must pickle.
        """
        return self._call(func, *args)[0]

    def _call(self, func, *args, **kwargs):
        """Return (``func(*args, **kwargs)``, whether a worker computed it)."""
        pool = self._pool if self._ready.is_set() else None
        if pool is not None:
            try:
                future = pool.submit(func, *args, **kwargs)
                with self._waiting():
                    return future.result(), True
            except BrokenExecutor:
                self._restart(pool)
        return func(*args, **kwargs), False

    def _restart(self, broken) -> None:
        with self._lock:
            if broken is not self._pool:
                return
            self.restarts += 1
            if self._logger is not None:
                self._logger.warning('the planning worker process died; starting another '
                                     '(planning in the node meanwhile)')
            broken.shutdown(wait=False, cancel_futures=True)
            self._start()

    def figures(self) -> dict:
        """Return the worker's figures for /diagnostics."""
        return {'plan_worker_ready': self.ready, 'plans_in_worker': self.worker_plans,
                'plans_in_node': self.local_plans, 'plan_worker_restarts': self.restarts}

    def close(self) -> None:
        """Stop the worker process (plans from now on are made in the calling process)."""
        with self._lock:
            pool, self._pool = self._pool, None
            self._ready.clear()
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
