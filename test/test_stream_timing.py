"""How the streaming thread asks the kernel to wake it on time (stream/timing.py)."""

import ctypes
import os
import platform
import sys
import threading

from biped_gait_planner.stream import timing
import pytest

LINUX = sys.platform.startswith('linux')
#: Linux prctl option: read the calling thread's timer slack.
PR_GET_TIMERSLACK = 30


def test_spin_lead_is_a_tenth_of_short_periods_and_capped():
    assert timing.spin_lead_ns(1e6) == 100_000  # 1 kHz: a tenth of the period
    assert timing.spin_lead_ns(2e6) == timing.SPIN_LEAD_NS  # 500 Hz: the cap
    assert timing.spin_lead_ns(1e7) == timing.SPIN_LEAD_NS
    assert timing.spin_lead_ns(1e5) == 10_000


def _in_thread(func):
    # The settings are per thread: a thread of its own leaves pytest's untouched.
    out = {}

    def body():
        out['result'] = func()
        if LINUX:
            out['slack'] = ctypes.CDLL(None).prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0)
    thread = threading.Thread(target=body)
    thread.start()
    thread.join()
    return out


@pytest.mark.skipif(not LINUX, reason='timer slack is a Linux prctl')
def test_fine_timer_slack_is_set_for_the_calling_thread_only():
    before = ctypes.CDLL(None).prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0)
    out = _in_thread(timing.fine_timer_slack)
    assert out['result'] is True
    assert out['slack'] == timing.TIMER_SLACK_NS
    assert ctypes.CDLL(None).prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0) == before


@pytest.mark.skipif(not LINUX or platform.machine() not in timing._SYS_SCHED_SETATTR,
                    reason='sched_setattr is called by number on Linux x86-64 and aarch64')
def test_short_time_slice_is_accepted_and_keeps_the_policy_and_nice():
    out = {}

    def body():
        nice = os.nice(0)
        out['result'] = timing.short_time_slice()
        # Still the fair scheduler, at the same nice value (sched_setattr sets both).
        out['policy'] = os.sched_getscheduler(0)
        out['nice'] = (nice, os.nice(0))
    thread = threading.Thread(target=body)
    thread.start()
    thread.join()
    assert out['result'] is True
    assert out['policy'] == os.SCHED_OTHER
    assert out['nice'][0] == out['nice'][1]
