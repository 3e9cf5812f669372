"""Admission of ~/plan requests while the node is busy (no ROS): wait alone, or busy."""

import threading
import time

from biped_gait_planner.core.params import GaitParams
from biped_gait_planner.stream import session as session_module
from biped_gait_planner.stream.session import BusyError, RequestError, WalkSession
import pytest


class _Backlog:
    """Stands in for the finisher and the recording: only their backlogs are read."""

    def __init__(self, backlog):
        self.backlog = backlog
        self.closing_backlog = 0
        self.gate = self
        self.quiet = threading.Event()
        self.quiet.set()


class _Streamer:

    def position(self):
        return None, 0, None, False


def _session(backlog):
    busy = _Backlog(backlog)
    return WalkSession(_Streamer(), busy, busy, None, None), busy


def test_a_lone_request_waits_for_the_backlog_and_is_admitted():
    session, busy = _session(session_module.MAX_BACKLOG + 3)
    threading.Timer(0.3, lambda: setattr(busy, 'backlog', 0)).start()
    session.admit(0.0, 1.0, GaitParams(), 50)  # returns once the backlog is down
    assert busy.backlog == 0


def test_waiters_beyond_the_limit_are_busy_and_a_wait_ends():
    session, busy = _session(session_module.MAX_BACKLOG + 1)
    errors = []

    def waiter():
        try:
            session.admit(0.0, 1.0, GaitParams(), 50)
        except BusyError as exc:
            errors.append(str(exc))
    waiters = [threading.Thread(target=waiter) for _ in range(session_module.MAX_PLAN_WAITERS)]
    for thread in waiters:
        thread.start()
    deadline = time.monotonic() + 30.0
    while session._admit_waiters._value and time.monotonic() < deadline:
        time.sleep(0.001)
    with pytest.raises(BusyError, match=f'{session_module.MAX_PLAN_WAITERS} requests wait'):
        session.admit(0.0, 1.0, GaitParams(), 50)
    for thread in waiters:
        thread.join(60.0)
    # Nobody lowered the backlog: each waiter is refused after ADMIT_WAIT_S, saying so.
    assert len(errors) == len(waiters)
    assert all(f'waited {session_module.ADMIT_WAIT_S:g} s' in e for e in errors)
    assert session._admit_waiters._value == session_module.MAX_PLAN_WAITERS


def test_a_long_walk_waits_until_little_else_is_queued():
    session, busy = _session(session_module.LONG_WALK_BACKLOG + 1)
    long_walk = GaitParams().with_overrides(
        {'walk.num_steps': session_module.LONG_WALK_STEPS + 5})
    session.admit(0.0, None, GaitParams(), 10_000)  # a short walk goes at once
    threading.Timer(0.3, setattr, (busy, 'backlog', session_module.LONG_WALK_BACKLOG)).start()
    session.admit(0.0, None, long_walk, 10_000)
    assert busy.backlog == session_module.LONG_WALK_BACKLOG


def test_a_goal_too_far_is_refused_for_its_reason_even_when_busy():
    session, busy = _session(session_module.MAX_BACKLOG + 10)
    with pytest.raises(RequestError, match='needs about') as exc:
        session.admit(0.0, 100.0, GaitParams(), 50)
    assert not isinstance(exc.value, BusyError)
