"""
The gait_planner node as its own process, exercised over ROS from this process.

One node per module (200 Hz, 2-step walks, bags in a temporary folder); the tests run in file
order and each leaves the node streaming.
"""

import json
import math
import pathlib
import re
import time

from biped_gait_planner import threadnames
from biped_gait_planner.bag.reader import BagReader
from biped_gait_planner.core.legs import JOINT_NAMES
from biped_gait_planner.core.walk import CARTESIAN_CHANNELS
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from harness.node import Client, stamp_ns, start_node, stop_node, wait_for
from harness.reliability import param_msg, value_of
from nav_msgs.msg import Path
from nav_msgs.srv import GetPlan
import numpy as np
import pytest
from rcl_interfaces.srv import GetParameters, SetParameters
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory
import yaml

RATE_HZ = 200.0
PERIOD_NS = 5_000_000
NODE = '/gait_planner'
MAX_REQUEST_STEPS = 1000
INFEASIBLE_ERROR = '(zmp.min_margin_m = 0.05)'  # more than any walk keeps


@pytest.fixture(scope='module')
def running(ros_env_module, tmp_path_factory):
    bags = tmp_path_factory.mktemp('bags')
    log = tmp_path_factory.mktemp('node_log') / 'node.log'
    # The sagittal walk, whatever walk.lateral's default (test_node_ros_3d.py has the 3D one)
    proc = start_node(ros_env_module, {'walk.lateral': False,
                                       'stream.rate_hz': RATE_HZ, 'walk.num_steps': 2,
                                       'walk.max_request_steps': MAX_REQUEST_STEPS,
                                       'record.directory': str(bags)}, log)
    client = Client(ros_env_module)
    subs = {
        'setpoints': client.subscribe(JointState, f'{NODE}/setpoints'),
        'joints': client.subscribe(JointState, f'{NODE}/joint_setpoints'),
        'hip_path': client.subscribe(Path, f'{NODE}/hip_path', 10, transient=True),
        'left_path': client.subscribe(Path, f'{NODE}/left_ankle_path', 10, transient=True),
        'trajectory': client.subscribe(JointTrajectory, f'{NODE}/trajectory', 10,
                                       transient=True),
        'diagnostics': client.subscribe(DiagnosticArray, '/diagnostics', 100),
    }
    ok = wait_for(lambda: len(subs['setpoints']) > 20 and subs['trajectory'], 30.0)
    if not ok:
        proc.kill()
        pytest.fail('node did not stream: ' + log.read_text()[-3000:])
    yield {'proc': proc, 'client': client, 'subs': subs, 'bags': bags, 'log': log}
    stop_node(proc, client)


def _diag(running, timeout=3.0):
    box = running['subs']['diagnostics']
    n = len(box)
    wait_for(lambda: len(box) > n, timeout)
    return {kv.key: kv.value for kv in box[-1].status[0].values}


def _plan(running, goal_x, start_x=0.0, frame='odom', start_frame=None, retry_busy=True,
          timeout_s=20.0):
    req = GetPlan.Request()
    req.start.header.frame_id = frame if start_frame is None else start_frame
    req.goal.header.frame_id = frame
    req.start.pose.position.x = start_x
    req.goal.pose.position.x = goal_x
    req.start.pose.orientation.w = req.goal.pose.orientation.w = 1.0
    # A `busy` refusal (the plan topics or bags of earlier walks still being written) is
    # retried as a client would, for a few seconds (unless ``retry_busy`` is False); any other
    # answer is returned.
    deadline = time.monotonic() + (10.0 if retry_busy else 0.0)
    while True:
        busy = running['log'].read_text().count('rejected: busy')
        plan = running['client'].call(GetPlan, f'{NODE}/plan', req, timeout=timeout_s).plan
        if plan.poses or time.monotonic() > deadline or \
                running['log'].read_text().count('rejected: busy') == busy:
            return plan
        time.sleep(0.3)


def _set(running, name, value):
    res = running['client'].call(SetParameters, f'{NODE}/set_parameters',
                                 SetParameters.Request(parameters=[param_msg(name, value)]))
    return res.results[0]


def _get(running, name):
    res = running['client'].call(GetParameters, f'{NODE}/get_parameters',
                                 GetParameters.Request(names=[name]))
    return value_of(res.values[0])


def test_threads_carry_their_names_in_proc(running):
    # top -H and the recording benchmark tell the node's threads apart by these names.
    names = set()
    for task in pathlib.Path(f"/proc/{running['proc'].pid}/task").iterdir():
        try:
            names.add((task / 'comm').read_text().strip())
        except OSError:
            continue
    expected = {threadnames.STREAM, threadnames.PREFETCH, threadnames.FINISHER,
                threadnames.CLOSER, threadnames.BAG_WRITER}
    assert expected <= names, names


def test_streams_on_the_grid_with_paths_and_trajectory(running):
    subs = running['subs']
    box = subs['setpoints']
    n = len(box)
    # A second of samples, however long a loaded machine takes to deliver them.
    assert wait_for(lambda: len(box) >= n + RATE_HZ, 30.0)
    window = list(box[n:])
    stamps = np.array([stamp_ns(m) for m in window])
    assert set(np.diff(stamps).tolist()) == {PERIOD_NS}  # no gap, no duplicate, on the grid
    msg = window[-1]
    assert tuple(msg.name) == CARTESIAN_CHANNELS
    assert len(msg.position) == 9 and len(msg.velocity) == 9
    joints = subs['joints'][-1]
    assert tuple(joints.name) == JOINT_NAMES
    assert len(joints.position) == 6 and len(joints.velocity) == 6 and len(joints.effort) == 6
    assert len(msg.effort) == 0 and len(subs['trajectory'][-1].points[1].effort) == 6
    traj = subs['trajectory'][-1]
    start = stamp_ns(traj)
    assert (stamps[0] - start) % PERIOD_NS == 0  # stamps = walk start + k / rate
    assert tuple(traj.joint_names) == JOINT_NAMES
    assert traj.points[0].time_from_start.sec == 0
    assert len(traj.points[1].accelerations) == 6
    path = subs['hip_path'][-1]
    assert path.header.frame_id == 'odom' and len(path.poses) > 10
    q = path.poses[5].pose.orientation
    assert abs(q.x) < 1e-12 and abs(q.z) < 1e-12 and abs(q.y ** 2 + q.w ** 2 - 1) < 1e-9
    left = subs['left_path'][-1]
    assert left.poses[0].pose.position.y > 0  # left foot at +hip_width/2
    diag = _diag(running)
    assert diag['state'] in ('walking', 'standing')
    assert float(diag['ik_reach_ratio']) <= 1.0
    assert 'stability_margin_m' in diag and 'realtime_status' in diag


def test_parameter_updates_rejected_with_reasons_and_accepted(running):
    res = _set(running, 'hip.liftoff_offset_m', -0.1)
    assert not res.successful
    assert 'hip.liftoff_offset_m' in res.reason and 'must be > 0' in res.reason
    res = _set(running, 'timing.apex_time_s', 0.1)  # cross-parameter rule T_d < T_m < T_c
    assert not res.successful
    assert 'timing.apex_time_s' in res.reason and 'timing.double_support_s' in res.reason
    res = _set(running, 'walk.method', 7)
    assert not res.successful
    res = _set(running, 'record.directory', '/tmp/elsewhere')
    assert not res.successful and 'read-only' in res.reason
    assert _get(running, 'hip.liftoff_offset_m') == 0.10
    assert _get(running, 'timing.apex_time_s') == 0.5
    # An accepted update applies to the next plan (SPEC 11: the smallest step count that keeps
    # each step <= step.length_m).
    before = _plan(running, 100.0)  # far goal: planned from the streamed state
    assert len(before.poses) > 0
    goal = before.poses[0].pose.position.x + 10.0  # >= 40 steps: D > 0.25 * 40 / 41
    res = _set(running, 'step.length_m', 0.4)  # breaks step.max_length_m >= step.length_m
    assert not res.successful and 'step.max_length_m' in res.reason
    advances = {}
    for length in (0.25, 0.23):
        assert _set(running, 'step.length_m', length).successful
        assert _get(running, 'step.length_m') == length
        trajectories = running['subs']['trajectory']
        n = len(trajectories)
        path = _plan(running, goal)
        assert len(path.poses) > 0
        # a 44-step walk: its plan topics take about 1 s to make in the worker (more when busy)
        assert wait_for(lambda: len(trajectories) > n, 30.0)
        last = trajectories[-1].points[-1].time_from_start
        duration = last.sec + last.nanosec * 1e-9
        assert abs(path.poses[-1].pose.position.x - goal) < 1e-6
        # The hip is periodic in the middle of the walk: x(t + T_c) = x(t) + D_s.
        x = np.array([pose.pose.position.x for pose in path.poses])
        t = np.linspace(0.0, duration, len(x))
        mid = 0.5 * duration - 0.45
        advance = np.interp(mid + 0.9, t, x) - np.interp(mid, t, x)
        advances[length] = advance
        assert advance <= length + 0.006, (length, advance)  # every step <= step.length_m
    # From the streamed state the distance is not a multiple of D_s: the smallest step count
    # gives D in (0.25 * 40 / 41, 0.25], measured here within 0.006 m.
    assert advances[0.25] > 0.25 * 40 / 41 - 0.006
    assert advances[0.23] < 0.25 * 40 / 41 - 0.006  # the accepted 0.23 m applies
    assert _set(running, 'step.length_m', 0.25).successful


def _warnings(running):
    return [ln for ln in running['log'].read_text().splitlines()
            if 'parameter update rejected: ' in ln]


@pytest.mark.parametrize('name, value, says', [
    ('stream.rate_hz', 5000.0, 'stream.rate_hz = 5000.0'),           # the descriptor's range
    ('hip.liftoff_offset_m', -0.1, 'must be > 0'),                    # a rule of the core
    ('timing.apex_time_s', 0.1, 'timing.double_support_s'),           # cross-parameter
    ('record.directory', '/tmp/elsewhere', 'read-only'),              # read-only
    ('walk.method', 'two', 'walk.method'),                            # the wrong type
    ('walk.no_such_parameter', 1.0, 'not a parameter of gait_planner'),  # undeclared
])
def test_every_refused_parameter_change_is_one_warn_line_in_the_log(running, name, value, says):
    """The caller gets the reason, and the node's log says the same in one WARN line."""
    before = _warnings(running)
    res = _set(running, name, value)
    assert not res.successful and name in res.reason
    assert wait_for(lambda: len(_warnings(running)) > len(before), 5.0), res.reason
    time.sleep(0.3)  # a second line, were there one, would be written by now
    (line,) = _warnings(running)[len(before):]
    assert '[WARN]' in line and name in line and repr(value) in line and says in line, line
    assert line.endswith(res.reason), (line, res.reason)


def test_bad_requests_get_an_empty_path_and_the_stream_goes_on(running):
    subs = running['subs']
    planned_before = running['log'].read_text().count(' steps, ')  # 'walk N (...): S steps, '
    bad = [
        {'goal_x': math.nan},
        {'goal_x': math.inf},
        {'goal_x': -80.0, 'start_x': -80.0 + 1.0},   # behind: more than 500 steps back
        {'goal_x': 1.0e4},                        # > 10000 steps of 0.25 m
        {'goal_x': 5.0, 'frame': 'map'},
        {'goal_x': 5.0, 'start_frame': 'base_link'},
    ]
    n = len(subs['setpoints'])
    for kwargs in bad:
        assert len(_plan(running, **kwargs).poses) == 0, kwargs
    time.sleep(0.3)
    after = list(subs['setpoints'][n:])
    stamps = np.array([stamp_ns(m) for m in after])
    assert len(after) > 10
    assert set(np.diff(stamps).tolist()) == {PERIOD_NS}
    log = running['log'].read_text()
    assert log.count(' steps, ') == planned_before  # no new walk: the previous plan is kept
    assert 'goal.pose = (nan' in log and 'must be finite' in log and 'behind' in log
    assert 'more than the maximum 10000' in log and "must be stream.frame_id ('odom')" in log


@pytest.mark.parametrize('field, set_field, says', [
    ('goal.pose.position.y', lambda r: setattr(r.goal.pose.position, 'y', 1.0),
     'goal.pose.position.y = 1.0: must be 0 (walk.lateral is false: the planar robot walks '
     'along x only)'),
    ('goal.pose.orientation', lambda r: (setattr(r.goal.pose.orientation, 'z', math.sin(0.5)),
                                         setattr(r.goal.pose.orientation, 'w', math.cos(0.5))),
     'goal.pose.orientation = (0.0, 0.0, 0.479'),
    ('goal.pose.orientation (walk.lateral)', lambda r: (
        setattr(r.goal.pose.orientation, 'z', math.sin(0.5)),
        setattr(r.goal.pose.orientation, 'w', math.cos(0.5))),
     'walk.lateral is false: the planar robot faces +x)'),
    ('start.pose.position.y', lambda r: setattr(r.start.pose.position, 'y', -0.2),
     'start.pose.position.y = -0.2: must be 0'),
])
def test_a_goal_off_the_x_axis_or_turned_is_refused_naming_the_field(running, field, set_field,
                                                                     says):
    """The planar robot refuses y and a heading naming walk.lateral, rather than drop them."""
    req = GetPlan.Request()
    req.start.header.frame_id = req.goal.header.frame_id = 'odom'
    req.start.pose.orientation.w = req.goal.pose.orientation.w = 1.0
    req.goal.pose.position.x = 3.5
    set_field(req)
    n = running['log'].read_text().count(says)
    assert len(running['client'].call(GetPlan, f'{NODE}/plan', req).plan.poses) == 0
    assert wait_for(lambda: running['log'].read_text().count(says) > n, 5.0), field


def test_takeover_mid_walk_has_no_jump(running):
    subs = running['subs']
    # Make sure a walk is running (standing -> start a long one), then replace it mid-walk.
    first = _plan(running, 30.0)
    assert len(first.poses)
    wait_for(lambda: _diag(running)['state'] == 'walking', 5.0)
    time.sleep(0.5)
    n = len(subs['setpoints'])
    m = len(subs['joints'])
    takeovers = int(_diag(running)['takeovers'])
    second = _plan(running, 30.0 + 0.75)
    assert len(second.poses)
    assert wait_for(lambda: int(_diag(running)['takeovers']) > takeovers, 6.0)
    time.sleep(0.3)
    diag = _diag(running)
    at = int(diag['continuity_at_stamp_ns'])
    assert float(diag['continuity_position_jump']) < 1e-9
    assert float(diag['continuity_velocity_jump']) < 1e-9
    assert float(diag['continuity_acceleration_jump']) < 1e-6  # method 3: C2
    cart = list(subs['setpoints'][n:])
    joints = list(subs['joints'][m:])
    for msgs, columns in ((cart, 9), (joints, 6)):
        stamps = np.array([stamp_ns(x) for x in msgs])
        assert np.all(np.diff(stamps) > 0)
        i = int(np.searchsorted(stamps, at))
        assert stamps[i] == at and 5 < i < len(stamps) - 5
        pos = np.array([x.position for x in msgs])
        vel = np.array([x.velocity for x in msgs])
        dt = np.diff(stamps)[:, None] * 1e-9
        # Position moves by about velocity * dt across the switch, as anywhere else.
        fd = np.diff(pos, axis=0) / dt
        mean_v = 0.5 * (vel[1:] + vel[:-1])
        err = np.abs(fd - mean_v)
        assert err[i - 1].max() <= 2.0 * err[i - 20:i - 2].max() + 1e-6
        # Velocity change across the switch is not larger than its neighbours' (no jump).
        dv = np.abs(np.diff(vel, axis=0))
        assert dv[i - 1].max() <= 1.5 * max(dv[i - 10:i - 2].max(), dv[i:i + 8].max()) + 1e-9
        # Second difference of velocity (acceleration jump) is smooth too.
        ddv = np.abs(np.diff(vel, 2, axis=0))
        neighbourhood = max(ddv[i - 12:i - 3].max(), ddv[i + 1:i + 10].max())
        assert ddv[i - 2:i].max() <= 3.0 * neighbourhood + 1e-6


def test_walks_are_planned_in_the_worker_process_once_it_is_ready(running):
    assert wait_for(lambda: _diag(running).get('plan_worker_ready') == 'True', 90.0)
    before = _diag(running)
    with running['client'].lock:
        hip_x = running['subs']['setpoints'][-1].position[6]
    assert len(_plan(running, hip_x + 1.0).poses)
    assert wait_for(lambda: int(_diag(running)['plans_in_worker'])
                    > int(before['plans_in_worker']), 10.0)
    after = _diag(running)
    assert int(after['plans_in_node']) == int(before['plans_in_node'])
    assert after['plan_worker_restarts'] == '0'


def test_a_failed_request_leaves_the_walk_waiting_to_take_over_alone(running):
    """
    A request that fails while a newer walk waits for its step boundary changes nothing.

    Walk A runs; walk P is planned to take over at one of A's boundaries shortly ahead; then a
    request that fails only after planning hundreds of steps (the feasibility check, last, with
    ``zmp.min_margin_m`` 0.05) is sent at once and answers after that boundary. P must still take
    over on time.
    """
    subs = running['subs']
    hip_x = CARTESIAN_CHANNELS.index('hip_x')
    first = _plan(running, 60.0)
    assert len(first.poses)
    a_start = stamp_ns(first)
    assert wait_for(lambda: stamp_ns(subs['setpoints'][-1]) >= a_start, 10.0)
    period_s = _get(running, 'timing.step_period_s')
    period_ns = int(round(period_s * 1e9))
    step_m = _get(running, 'step.length_m')
    tries, ahead_s = [], 0.25
    for _ in range(8):
        # Boundaries of A (and of the P walks planned from it): every step period from its
        # first stamp. P is requested ``ahead_s`` before one, more than the planning lead.
        b = a_start + int(math.ceil((time.time_ns() + (ahead_s + 0.05) * 1e9 - a_start)
                                    / period_ns)) * period_ns
        time.sleep(max(0.0, (b - time.time_ns()) * 1e-9 - ahead_s))
        # 3 m past the hip at the boundary: the last sample received may be old on a busy
        # machine, and the hip walks on by a step length per step period meanwhile.
        last = subs['setpoints'][-1]
        behind_s = max(0.0, (b - stamp_ns(last)) * 1e-9)
        walk_p = _plan(running, last.position[hip_x] + 3.0 + behind_s * step_m / period_s)
        assert len(walk_p.poses), running['log'].read_text()[-2000:]
        s_p = stamp_ns(walk_p)
        assert (s_p - a_start) % period_ns == 0  # P takes over at a boundary of A
        if s_p != b:  # the node needed a longer lead (a busy machine): ask earlier
            tries.append(('next boundary', ahead_s))
            ahead_s += 0.1
            continue
        # The failing request: hundreds of steps planned, then refused by the feasibility
        # check (no walk keeps its exact ZMP 50 mm inside the support).
        assert _set(running, 'zmp.min_margin_m', 0.05).successful
        errors = running['log'].read_text().count(INFEASIBLE_ERROR)
        sent_ns = time.time_ns()
        try:   # hundreds of steps: on a loaded machine the answer takes tens of seconds
            failed = _plan(running, subs['setpoints'][-1].position[hip_x]
                           + 0.245 * MAX_REQUEST_STEPS, retry_busy=False, timeout_s=120.0)
        finally:   # the next tests plan with the default gate, whatever happened here
            answered_ns = time.time_ns()
            assert _set(running, 'zmp.min_margin_m', 0.01).successful
        assert len(failed.poses) == 0
        if running['log'].read_text().count(INFEASIBLE_ERROR) == errors or sent_ns >= s_p:
            tries.append(('refused before planning or sent late', (answered_ns - s_p) * 1e-9))
            continue  # it did not plan while P was waiting
        tries.append(('failed after the boundary by', (answered_ns - s_p) * 1e-9))
        if answered_ns > s_p + 0.1e9:  # well after: the answer's way back takes ~ms
            break
        ahead_s = max(0.15, ahead_s - 0.1)
    else:
        pytest.fail(f'the failing request never outlasted the boundary: {tries}')
    print('\nfailed request while a walk waits, tries:', tries)
    # P took over at its boundary (with the failed request dropping it, A would walk on).
    assert wait_for(lambda: int(_diag(running)['continuity_at_stamp_ns']) == s_p, 5.0), \
        (tries, running['log'].read_text()[-3000:])
    assert wait_for(lambda: stamp_ns(subs['setpoints'][-1]) > s_p, 5.0)
    stamps = np.array([stamp_ns(m) for m in list(subs['setpoints'])])
    stamps = stamps[stamps >= s_p - 1_000_000_000]
    assert s_p in stamps and set(np.diff(stamps).tolist()) == {PERIOD_NS}


def test_autostart_off_holds_the_plan_until_start(running):
    subs = running['subs']
    hip_x = CARTESIAN_CHANNELS.index('hip_x')
    assert _set(running, 'stream.autostart', False).successful
    try:
        takeovers = int(_diag(running)['takeovers'])
        held = _plan(running, subs['setpoints'][-1].position[hip_x] + 6.0)
        assert len(held.poses)  # the answer is the planned walk's hip path
        time.sleep(1.5)
        assert int(_diag(running)['takeovers']) == takeovers  # held: nothing took over
        assert 'call ~/start to stream it' in running['log'].read_text()
        res = running['client'].call(Trigger, f'{NODE}/start', Trigger.Request())
        assert res.success and 'takes over at the next step boundary' in res.message, \
            res.message
        at = int(re.search(r'stamp (\d+)', res.message).group(1))
        assert wait_for(lambda: int(_diag(running)['continuity_at_stamp_ns']) == at, 5.0)
        assert int(_diag(running)['takeovers']) == takeovers + 1
        # A held walk that cannot start (the streamed walk has passed its goal) stays held.
        x = subs['setpoints'][-1].position[hip_x]
        held = _plan(running, x + 1.5)
        assert len(held.poses), running['log'].read_text()[-2000:]
        assert wait_for(lambda: subs['setpoints'][-1].position[hip_x] > x + 1.6, 15.0)
        for _ in range(2):
            res = running['client'].call(Trigger, f'{NODE}/start', Trigger.Request())
            assert not res.success and 'cannot start the planned walk (it stays held)' in \
                res.message and 'behind' in res.message, res.message
        assert int(_diag(running)['takeovers']) == takeovers + 1
    finally:
        assert _set(running, 'stream.autostart', True).successful


def test_stop_and_start_services(running):
    client, subs = running['client'], running['subs']
    res = client.call(Trigger, f'{NODE}/stop', Trigger.Request())
    assert res.success and 'stopped walk' in res.message
    last = int(re.search(r'last stamp (\d+)', res.message).group(1))
    # Delivery may lag on a busy machine: wait for the last sample published, then nothing.
    assert wait_for(lambda: stamp_ns(subs['setpoints'][-1]) >= last, 5.0)
    n = len(subs['setpoints'])
    time.sleep(0.4)
    assert len(subs['setpoints']) == n  # nothing while stopped
    assert stamp_ns(subs['setpoints'][-1]) == last
    res = client.call(Trigger, f'{NODE}/stop', Trigger.Request())
    assert res.success and 'not streaming' in res.message
    assert _diag(running)['state'] == 'idle'
    res = client.call(Trigger, f'{NODE}/start', Trigger.Request())
    assert res.success and 'resumed' in res.message
    assert wait_for(lambda: len(subs['setpoints']) > n + 20, 5.0)
    resumed = list(subs['setpoints'][n:])
    assert stamp_ns(resumed[0]) > last
    assert set(np.diff([stamp_ns(m) for m in resumed]).tolist()) == {PERIOD_NS}
    res = client.call(Trigger, f'{NODE}/start', Trigger.Request())
    assert res.success and 'already streaming' in res.message


def test_bags_hold_the_walks(running):
    bags = sorted(p for p in running['bags'].iterdir() if p.is_dir())
    assert len(bags) >= 3  # start-up walk, plans, takeover, resume
    closed = [p for p in bags if (p / 'metadata.yaml').exists()]
    assert closed
    with Reader(closed[0]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts[f'{NODE}/setpoints'] == counts[f'{NODE}/joint_setpoints'] > 0
    assert counts[f'{NODE}/trajectory'] == 1 and counts[f'{NODE}/hip_path'] == 1


def test_an_infeasible_walk_is_refused_or_streamed_with_a_warning_when_allowed(running):
    """The paper's offsets hip leaves the support: refused; walk.allow_infeasible streams it."""
    subs = running['subs']
    hip_x = CARTESIAN_CHANNELS.index('hip_x')
    assert _set(running, 'hip.mode', 'offsets').successful
    try:
        refusals = running['log'].read_text().count('ZMP')
        refused = _plan(running, subs['setpoints'][-1].position[hip_x] + 2.0)
        assert len(refused.poses) == 0
        assert wait_for(lambda: running['log'].read_text().count('ZMP') > refusals, 3.0)
        line = [ln for ln in running['log'].read_text().splitlines() if 'ZMP' in ln][-1]
        assert '[WARN]' in line and ' mm ' in line, line
        # one line naming the request and the reason
        assert re.search(r'~/plan \(start x = 0 \(odom\), goal x = [\d.]+ \(odom\)\) '
                         r'rejected: step \d+: ZMP', line), line
        assert _set(running, 'walk.allow_infeasible', True).successful
        allowed = _plan(running, subs['setpoints'][-1].position[hip_x] + 2.0)
        assert len(allowed.poses) > 0
        start_ns = stamp_ns(allowed)
        assert wait_for(lambda: stamp_ns(subs['setpoints'][-1]) > start_ns, 10.0)
        box = subs['diagnostics']

        def flagged():
            status = box[-1].status[0] if len(box) else None
            return status is not None and status.level == DiagnosticStatus.ERROR and \
                'under zmp.min_margin_m' in status.message
        assert wait_for(flagged, 5.0), box[-1].status[0].message if len(box) else 'none'
        values = {kv.key: kv.value for kv in box[-1].status[0].values}
        assert float(values['zmp_outside_support_m']) > 0.005  # the offsets hip's exact ZMP
        assert 'streaming an infeasible walk' in running['log'].read_text()
    finally:
        assert _set(running, 'walk.allow_infeasible', False).successful
        assert _set(running, 'hip.mode', 'zmp').successful


def test_a_long_walk_asked_for_in_the_last_swing_starts_when_the_robot_stands(running):
    """Walking on from a walk coming to a stop is infeasible on the exact ZMP: no takeover."""
    subs = running['subs']
    hip_x = CARTESIAN_CHANNELS.index('hip_x')
    # let any earlier walk end, then a two-step walk whose last swing starts at 1.8 s
    assert wait_for(lambda: abs(subs['setpoints'][-1].velocity[hip_x]) < 1e-9, 30.0)
    short = _plan(running, subs['setpoints'][-1].position[hip_x] + 0.5)
    assert len(short.poses) > 0
    start_ns = stamp_ns(short)
    end_ns = start_ns + int(round((3 * 0.9 + 0.15 + 0.5) * 1e9))
    assert wait_for(lambda: stamp_ns(subs['setpoints'][-1]) >= start_ns + 1_300_000_000, 10.0)
    fallbacks = running['log'].read_text().count('no takeover at the last swing')
    long_walk = _plan(running, subs['setpoints'][-1].position[hip_x] + 30.0)
    assert len(long_walk.poses) > 0, running['log'].read_text()[-2000:]
    assert stamp_ns(long_walk) >= end_ns   # from the standing pose, after the short walk
    print('\nfallback from the last swing logged:',
          running['log'].read_text().count('no takeover at the last swing') > fallbacks)


def test_diagnostics_judge_the_recent_window_and_name_the_last_refusal(running):
    box = running['subs']['diagnostics']

    def status():
        return box[-1].status[0] if len(box) else None
    # A feasible walk's figures are reported and OK.
    hip_x = CARTESIAN_CHANNELS.index('hip_x')
    walk = _plan(running, running['subs']['setpoints'][-1].position[hip_x] + 3.0)
    assert len(walk.poses)
    assert wait_for(lambda: float(_diag(running).get('zmp_outside_support_m', 1.0)) <= 0.005,
                    10.0)
    values = _diag(running)
    assert 0.0 < float(values['joint_speed_limit_ratio']) < 1.0
    assert float(values['joint_limit_clearance_rad']) > 0.0
    refusals = int(values['plan_refusals'])
    assert len(_plan(running, math.nan).poses) == 0

    def after_refusal():   # the first status that counts this refusal (an earlier test's
        st = status()      # refusal may still be in the 10 s window before it)
        values = {kv.key: kv.value for kv in st.values} if st is not None else {}
        return st if int(values.get('plan_refusals', -1)) == refusals + 1 else None
    assert wait_for(lambda: after_refusal() is not None, 5.0)
    refused = after_refusal()
    assert refused.level >= DiagnosticStatus.WARN and 'goal x = nan' in refused.message
    values = {kv.key: kv.value for kv in refused.values}
    assert values['last_refused_request'].startswith('~/plan (start x = 0 (odom), goal x = nan')
    # Ten seconds later the refusal is history: named in the values, not a problem any more.
    assert wait_for(lambda: 'rejected' not in status().message, 30.0), status().message
    values = {kv.key: kv.value for kv in status().values}
    assert 'goal x = nan' in values['last_refused_request']


def test_an_empty_start_plans_from_the_streamed_state_without_disagreeing(running):
    subs = running['subs']
    hip_x = CARTESIAN_CHANNELS.index('hip_x')
    before = running['log'].read_text().count('disagrees')
    req = GetPlan.Request()   # start left empty: no frame, all zeros
    req.goal.header.frame_id = 'odom'
    req.goal.pose.position.x = subs['setpoints'][-1].position[hip_x] + 2.0
    req.goal.pose.orientation.w = 1.0
    plan = running['client'].call(GetPlan, f'{NODE}/plan', req).plan
    assert len(plan.poses) and abs(plan.poses[-1].pose.position.x - req.goal.pose.position.x) \
        < 1e-6
    # A start given and far from the streamed state is logged as disagreeing.
    assert len(_plan(running, req.goal.pose.position.x + 1.0, start_x=-3.0).poses)
    # (logged by the finisher after the answer: seconds later on a loaded machine)
    assert wait_for(lambda: running['log'].read_text().count('disagrees') == before + 1, 60.0)
    time.sleep(0.5)
    assert running['log'].read_text().count('disagrees') == before + 1


def test_tf_is_broadcast_with_tf2_msgs_or_said_missing(running):
    try:
        from tf2_msgs.msg import TFMessage
    except ImportError:   # the PyPI wheels have no tf2_msgs: the node says so once
        assert running['log'].read_text().count('no TF: tf2_msgs is not installed') == 1
        return
    box = running['client'].subscribe(TFMessage, '/tf', 10)
    assert wait_for(lambda: len(box) > 0, 5.0)
    (tf,) = box[-1].transforms
    assert tf.header.frame_id == 'odom' and tf.child_frame_id == 'pelvis'


def test_a_walk_has_one_bag_closed_record_tail_s_after_it_stands(running):
    """
    The bag of a walk closes record.tail_s after its final pose; the stream goes on unrecorded.

    Only stamps inside the bag are compared (with the walk's start and duration); the waits are
    generous conditions.
    """
    subs = running['subs']
    hip_x = CARTESIAN_CHANNELS.index('hip_x')
    res = _set(running, 'record.tail_s', -1.0)
    assert not res.successful and res.reason.startswith('record.tail_s = -1.0: '), res.reason
    assert 'must be >= 0' in res.reason
    tail_s = 0.4  # not the default: the parameter is what counts
    assert _set(running, 'record.tail_s', tail_s).successful
    try:
        walk = _plan(running, subs['setpoints'][-1].position[hip_x] + 1.0)
    finally:
        assert _set(running, 'record.tail_s', 1.0).successful
    assert len(walk.poses), running['log'].read_text()[-2000:]
    start_ns = stamp_ns(walk)
    # Its number: the walk streamed once its first sample is (a walk that it replaced before
    # that walk started may have had the same first stamp).
    assert wait_for(lambda: stamp_ns(subs['setpoints'][-1]) >= start_ns, 20.0)
    number = int(_diag(running)['walk'])

    def closed():
        return [p for p in running['bags'].glob(f'gait_planner_*_walk{number:04d}*')
                if (p / 'metadata.yaml').exists()]
    assert wait_for(closed, 60.0, step=0.2), running['log'].read_text()[-3000:]
    (folder,) = closed()
    assert wait_for(lambda: f'bag of walk {number} closed (walk done)' in
                    running['log'].read_text(), 10.0)
    with BagReader(folder) as bag:
        custom = bag.custom_data
    with Reader(folder) as reader:
        conns = [c for c in reader.connections if c.topic == f'{NODE}/setpoints']
        stamps = np.array([t for _, t, _ in reader.messages(connections=conns)])
    assert int(custom['gait_planner.walk_start_ns']) == start_ns
    duration_ns = int(round(json.loads(custom['gait_planner.summary'])['duration_s'] * 1e9))
    tail_end = start_ns + duration_ns + int(tail_s * 1e9)
    # Every sample of the walk and of its tail, on the grid; none later.
    assert stamps[0] == start_ns and set(np.diff(stamps).tolist()) == {PERIOD_NS}
    assert tail_end - PERIOD_NS < stamps[-1] <= tail_end
    # The stored parameters: every one, the node-only ones included (their defaults or -p).
    stored = yaml.safe_load(custom['gait_planner.params'])['gait_planner']['ros__parameters']
    assert stored['record.tail_s'] == tail_s
    assert stored['record.max_bag_bytes'] == 1073741824  # default 1 GiB
    assert stored['walk.max_request_steps'] == MAX_REQUEST_STEPS
    assert stored['stream.realtime_priority'] == 0

    # The stream goes on after the bag has closed: the standing pose, with no new bag.
    folders = sorted(p.name for p in running['bags'].iterdir())
    assert wait_for(lambda: stamp_ns(subs['setpoints'][-1]) > stamps[-1] + 500_000_000, 10.0)
    later = [m for m in list(subs['setpoints']) if stamp_ns(m) > stamps[-1]]
    after = np.array([stamp_ns(m) for m in later])
    assert after[0] == stamps[-1] + PERIOD_NS and set(np.diff(after).tolist()) == {PERIOD_NS}
    assert all(abs(m.velocity[hip_x]) < 1e-9 for m in later)
    assert sorted(p.name for p in running['bags'].iterdir()) == folders
