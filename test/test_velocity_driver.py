"""
The ``~/cmd_vel`` driver's decisions, on a stand-in session and clock (no ROS, no planning).

:class:`~biped_gait_planner.stream.velocity.VelocityDriver` plans each step once; a newer
command plans the step waiting for its boundary again (at most every REPLAN_S), so that a
change reaches the next boundary. The node tests (``test_node_cmd_vel``) walk it for real.
"""

import threading

from biped_gait_planner.core.params import GaitParams
from biped_gait_planner.stream.velocity import REPLAN_S, VelocityDriver
import pytest


class Seg:
    """A planned segment as the driver reads it."""

    def __init__(self, strides):
        self.info = type('Info', (), {'strides': strides})()
        self.plan = type('Plan', (), {'limited': ()})()


class Session:
    """Streams ``base``; a plan waits for its boundary as ``pending`` (as the real one)."""

    def __init__(self):
        self.lock = threading.RLock()
        self.base, self.pending, self.planned = Seg([(0.1, 0.0, 0.0)]), None, []

    def state(self):
        return self.base, 0, self.pending, True

    def plan(self, request_start_x, goal_x, params, strides=None):
        self.planned.append(strides[0] if strides else None)
        self.pending = Seg(strides)   # (replaces the pending one, as WalkSession.plan does)
        return self.pending


class Logger:
    """Keeps what the driver logs."""

    def __init__(self):
        self.lines = []

    def info(self, text):
        self.lines.append(text)

    warning = info


@pytest.fixture
def driven():
    now = [0.0]
    session = Session()
    driver = VelocityDriver(session, GaitParams, Logger(), clock=lambda: now[0])
    return driver, session, now


def test_a_newer_command_plans_the_waiting_step_again_at_most_every_replan_s(driven):
    driver, session, now = driven
    driver.on_twist(0.15, 0.0, 0.0)
    driver.tick()
    assert session.planned == [(0.15, 0.0, 0.0)]
    driver.tick()   # the same command: planned already
    assert len(session.planned) == 1
    now[0] = 0.1
    driver.on_twist(0.15, 0.0, 0.3)
    driver.tick()   # newer, but REPLAN_S has not passed since the plan
    assert len(session.planned) == 1
    now[0] = REPLAN_S
    driver.on_twist(0.15, 0.0, 0.3)
    driver.tick()
    assert session.planned == [(0.15, 0.0, 0.0), (0.15, 0.0, 0.3)]
    now[0] = 2.0 * REPLAN_S + 0.01
    driver.on_twist(0.15, 0.0, 0.3)
    driver.tick()   # planned for this command already
    assert len(session.planned) == 2
    driver.on_twist(0.0, 0.0, 0.0)
    driver.tick()   # a stop is a newer command too: the next step stops
    assert session.planned[-1] is None


def test_a_step_the_driver_did_not_plan_is_not_replaced(driven):
    driver, session, now = driven
    driver.on_twist(0.15, 0.0, 0.0)
    driver.tick()
    session.pending = Seg(None)   # a ~/plan's walk waits for its boundary
    now[0] = 1.0
    driver.on_twist(0.15, 0.0, 0.3)
    driver.tick()
    assert len(session.planned) == 1
