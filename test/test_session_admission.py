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


def test_while_one_waits_the_others_are_busy_and_a_lone_wait_ends():
    session, busy = _session(session_module.MAX_BACKLOG + 1)
    errors = []

    def first():
        try:
            session.admit(0.0, 1.0, GaitParams(), 50)
        except BusyError as exc:
            errors.append(str(exc))
    waiter = threading.Thread(target=first)
    waiter.start()
    deadline = time.monotonic() + 30.0
    while not session._admit_waiting and time.monotonic() < deadline:
        time.sleep(0.001)
    with pytest.raises(BusyError, match='another request is waiting'):
        session.admit(0.0, 1.0, GaitParams(), 50)
    waiter.join(60.0)
    # Nobody lowered the backlog: the lone waiter is refused after ADMIT_WAIT_S, saying so.
    assert len(errors) == 1 and f'waited {session_module.ADMIT_WAIT_S:g} s' in errors[0]
    assert not session._admit_waiting


def test_a_long_walk_waits_for_the_node_to_be_idle():
    session, busy = _session(0)
    busy.quiet.clear()  # an answer is being sent
    threading.Timer(0.3, busy.quiet.set).start()
    session.admit(0.0, None, GaitParams().with_overrides(
        {'walk.num_steps': session_module.LONG_WALK_STEPS + 5}), 10_000)
    assert busy.quiet.is_set()


def test_a_goal_too_far_is_refused_for_its_reason_even_when_busy():
    session, busy = _session(session_module.MAX_BACKLOG + 10)
    with pytest.raises(RequestError, match='needs about') as exc:
        session.admit(0.0, 100.0, GaitParams(), 50)
    assert not isinstance(exc.value, BusyError)
