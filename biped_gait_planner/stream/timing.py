"""
How the streaming thread asks the kernel to wake it on time (Linux; elsewhere nothing changes).

Measured on this 2-core VM (``time.sleep`` to absolute deadlines, 1-10 ms apart): a sleeping
thread woke 0.10-0.16 ms late when the machine was idle (its core had to leave its idle state)
and 25-60 us late when busy, with a p99.9 of 2.4-3.3 ms when other processes kept both cores
busy. Three remedies, each here:

- the thread's timer slack (:func:`fine_timer_slack`): the kernel may defer a sleeper's wake-up
  by this much to batch timers; its default is 50 us;
- a short time slice (:func:`short_time_slice`): with the EEVDF scheduler (Linux 6.12 on) a
  thread that asks for a short slice gets an earlier virtual deadline, so it preempts the
  processes that keep the cores busy as soon as it wakes (p99.9 0.15-0.44 ms, against
  2.5-4 ms without it, spinning as below); older kernels accept and ignore it;
- spinning on the clock for the last :func:`spin_lead_ns` before a deadline (in
  :class:`~.streamer.Streamer`), after sleeping until then: within a few microseconds of it.
"""

import ctypes
import os
import platform

#: The streaming thread spins on the clock for the last this long before each deadline ...
SPIN_LEAD_NS = 150_000
#: ... but for at most this share of a sample period (a tenth of a core at 1 kHz).
SPIN_PERIOD_SHARE = 0.1
#: The streaming thread's timer slack (ns); Linux's default is 50 us.
TIMER_SLACK_NS = 1
#: The streaming thread's time slice (ns) under the fair scheduler: the shortest Linux takes.
TIME_SLICE_NS = 100_000
#: Linux prctl option: the thread's timer slack.
_PR_SET_TIMERSLACK = 29
#: Linux system call numbers of sched_setattr, by machine, and the policy SCHED_OTHER.
_SYS_SCHED_SETATTR = {'x86_64': 314, 'aarch64': 274}
_SCHED_OTHER = 0


class _SchedAttr(ctypes.Structure):
    """Linux's ``struct sched_attr`` (the first version, with the utilisation clamps)."""

    _fields_ = [('size', ctypes.c_uint32), ('sched_policy', ctypes.c_uint32),
                ('sched_flags', ctypes.c_uint64), ('sched_nice', ctypes.c_int32),
                ('sched_priority', ctypes.c_uint32), ('sched_runtime', ctypes.c_uint64),
                ('sched_deadline', ctypes.c_uint64), ('sched_period', ctypes.c_uint64),
                ('sched_util_min', ctypes.c_uint32), ('sched_util_max', ctypes.c_uint32)]


def spin_lead_ns(period_ns: float) -> int:
    """
    Return how long before a deadline the streaming thread stops sleeping and spins.

    Parameters
    ----------
    period_ns : float
        The sample period of the stream (ns).

    Returns
    -------
    int
        :data:`SPIN_LEAD_NS`, or :data:`SPIN_PERIOD_SHARE` of the period if that is shorter.

    """
    return int(min(SPIN_LEAD_NS, SPIN_PERIOD_SHARE * period_ns))


def _libc():
    try:
        return ctypes.CDLL(None, use_errno=True)
    except OSError:
        return None


def fine_timer_slack() -> bool:
    """
    Let the kernel wake the calling thread at most :data:`TIMER_SLACK_NS` late.

    Returns
    -------
    bool
        True when the slack was set; False where it cannot be (not Linux).

    """
    libc = _libc()
    try:
        return libc is not None and libc.prctl(_PR_SET_TIMERSLACK, TIMER_SLACK_NS, 0, 0, 0) == 0
    except AttributeError:
        return False


def short_time_slice() -> bool:
    """
    Ask the fair scheduler for a :data:`TIME_SLICE_NS` slice for the calling thread.

    Its nice value is kept (sched_setattr sets it too).

    Returns
    -------
    bool
        True when the kernel took the request (a kernel before 6.12 takes it and keeps its
        own slice), False where it cannot be asked (not Linux on x86-64 or aarch64).

    """
    libc = _libc()
    number = _SYS_SCHED_SETATTR.get(platform.machine())
    if libc is None or number is None:
        return False
    attr = _SchedAttr(size=ctypes.sizeof(_SchedAttr), sched_policy=_SCHED_OTHER,
                      sched_nice=os.nice(0), sched_runtime=TIME_SLICE_NS)
    try:
        return libc.syscall(number, 0, ctypes.byref(attr), 0) == 0
    except AttributeError:
        return False
