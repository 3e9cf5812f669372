"""The planning worker process: the same plans as in-process, errors that cross, restarts."""

import os
import signal
import subprocess
import sys
import time

from biped_gait_planner.core.errors import ParameterError, PlanningError
from biped_gait_planner.core.params import GaitParams
from biped_gait_planner.core.planner import plan_walk
from biped_gait_planner.stream.planning import PlanWorker
import numpy as np
import pytest

READY_S = 120.0
#: Sagittal: its shortest walks from rest are refused (a 5 cm step: the single support margin).
SAGITTAL = GaitParams().with_overrides({'walk.lateral': False})


class _Log:

    def __init__(self):
        self.lines = []

    def info(self, text):
        self.lines.append(('info', text))

    def warning(self, text):
        self.lines.append(('warning', text))


@pytest.fixture(scope='module')
def worker():
    log = _Log()
    w = PlanWorker(log)
    assert w.wait_ready(READY_S), 'the worker process did not start'
    yield w
    w.close()


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie is dead too.
    with open(f'/proc/{pid}/stat') as f:
        return f.read().split(')')[-1].split()[0] != 'Z'


def _same(a, b):
    t = a.grid(1000.0)
    sa, sb = a.sample(t), b.sample(t)
    for name in ('position', 'velocity', 'acceleration', 'joint_position', 'zmp_x_m'):
        # bit for bit: a plan depends on its request only, not on what the process planned
        # before it (under pytest-xdist this process has planned other tests' walks)
        np.testing.assert_array_equal(getattr(sa, name), getattr(sb, name))
    assert a.infeasibility == b.infeasibility
    assert a.summary == b.summary


def test_plans_in_the_worker_equal_plans_in_the_process(worker):
    params = GaitParams()
    before = worker.worker_plans
    fresh = worker.plan(params, start_x_m=0.5, goal_x_m=2.5)
    _same(fresh, plan_walk(params, start_x_m=0.5, goal_x_m=2.5))
    boundary = fresh.boundary_state(2.0)
    taken = worker.plan(params, start=boundary, goal_x_m=4.0)
    _same(taken, plan_walk(params, start=boundary, goal_x_m=4.0))
    assert worker.worker_plans == before + 2
    assert worker.pids and os.getpid() not in worker.pids


def test_errors_cross_with_their_fields(worker):
    with pytest.raises(ParameterError) as exc:
        worker.plan(SAGITTAL, start_x_m=1.0, goal_x_m=0.5)   # the 3D robot walks back
    assert exc.value.name == 'goal_x_m' and exc.value.value == 0.5
    assert 'ahead of the start x' in exc.value.rule
    with pytest.raises(PlanningError) as here:
        plan_walk(SAGITTAL, start_x_m=0.0, goal_x_m=0.05)
    with pytest.raises(PlanningError) as there:
        worker.plan(SAGITTAL, start_x_m=0.0, goal_x_m=0.05)
    assert str(there.value) == str(here.value) and 'ZMP' in str(there.value)
    assert (there.value.name, there.value.step, there.value.time_s) == (
        here.value.name, here.value.step, here.value.time_s)


def test_a_killed_worker_is_replaced_and_no_plan_is_lost():
    log = _Log()
    w = PlanWorker(log)
    try:
        assert w.wait_ready(READY_S)
        pid = w.pids[0]
        os.kill(pid, signal.SIGKILL)
        deadline = time.monotonic() + 30.0
        while _alive(pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        # This plan finds the worker dead: planned here, and the worker started again.
        plan = w.plan(GaitParams(), goal_x_m=1.5)
        assert plan.goal_x_m == pytest.approx(1.5)
        assert w.restarts == 1 and w.local_plans >= 1
        assert any(kind == 'warning' and 'died' in text for kind, text in log.lines)
        assert w.wait_ready(READY_S)
        assert w.pids and pid not in w.pids
        w.plan(GaitParams(), goal_x_m=1.0)
        assert w.worker_plans >= 1
    finally:
        w.close()
    assert not w.pids and not w.ready


def test_close_ends_the_worker_and_later_plans_are_made_here():
    w = PlanWorker()
    assert w.wait_ready(READY_S)
    pids = w.pids
    w.close()
    assert pids and not any(_alive(pid) for pid in pids)
    w.plan(GaitParams(), goal_x_m=1.0)
    assert w.local_plans == 1


def test_run_computes_in_a_worker_what_the_process_would(worker):
    from biped_gait_planner.core.handoff import trajectory_points
    plan = plan_walk(GaitParams())
    there, here = worker.run(trajectory_points, plan), trajectory_points(plan)
    np.testing.assert_array_equal(there.positions, here.positions)
    np.testing.assert_array_equal(there.times_s, here.times_s)
    assert len(worker.pids) == 2


def test_disabled_starts_no_process():
    w = PlanWorker(enabled=False)
    assert not w.pids and not w.wait_ready(0.0)
    w.plan(GaitParams(), goal_x_m=1.0)
    assert w.local_plans == 1 and w.worker_plans == 0


SCRIPT = r"""
import os, sys, time
from biped_gait_planner.stream.planning import PlanWorker
w = PlanWorker()
assert w.wait_ready(120.0)
time.sleep(3.0)  # both workers started
print(*w.pids, flush=True)
os._exit(0)  # no close(): as if the node were killed
"""


def test_the_worker_ends_with_a_killed_parent():
    out = subprocess.run([sys.executable, '-c', SCRIPT], capture_output=True, text=True,
                         timeout=180, check=True).stdout
    pids = [int(word) for word in out.split()]
    assert pids
    deadline = time.monotonic() + 30.0
    while any(_alive(pid) for pid in pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(_alive(pid) for pid in pids)


def test_the_core_errors_pickle_with_every_field():
    import pickle
    error = pickle.loads(pickle.dumps(PlanningError('step 3: no room', name='step.length_m',
                                                    step=3, time_s=1.25)))
    assert (str(error), error.name, error.step, error.time_s) == (
        'step 3: no room', 'step.length_m', 3, 1.25)
    error = pickle.loads(pickle.dumps(ParameterError('timing.step_period_s', -1.0, 'must be > 0')))
    assert (error.name, error.value, error.rule) == ('timing.step_period_s', -1.0, 'must be > 0')
    assert str(error) == 'timing.step_period_s = -1.0: must be > 0'
