"""
The gait_planner node with ``walk.lateral:=true`` (the 3D walk), over ROS from this process.

One node per module (1 kHz, 2-step walks, bags in a temporary folder); the tests run in file
order and each leaves the node streaming. What is received is compared with the core's plan of
the same request; the bags are checked with ``biped_gait verify`` as a user runs it.
"""

import math
import os
import subprocess
import sys
import time

from biped_gait_planner.bag.qos import QosSpec
from biped_gait_planner.bag.reader import BagReader
from biped_gait_planner.bag.recorder import BagRecorder
from biped_gait_planner.core.legs import JOINT_NAMES
from biped_gait_planner.core.legs3d import JOINT_NAMES_3D
from biped_gait_planner.core.params import load_params
from biped_gait_planner.core.planner import plan_walk
from biped_gait_planner.core.walk import CARTESIAN_CHANNELS
from diagnostic_msgs.msg import DiagnosticArray
from harness.node import Client, qos, stamp_ns, start_node, stop_node, TABLE1, wait_for
from harness.reliability import param_msg
from nav_msgs.msg import Odometry, Path
from nav_msgs.srv import GetPlan
import numpy as np
import pytest
from rcl_interfaces.srv import SetParameters
from rclpy.serialization import deserialize_message
from rosbags.typesys import get_typestore, Stores
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory
import yaml

RATE_HZ = 1000.0
PERIOD_NS = 1_000_000
NODE = '/gait_planner'
CHANNELS_3D = CARTESIAN_CHANNELS + ('left_ankle_y', 'right_ankle_y', 'hip_y', 'left_foot_yaw',
                                    'right_foot_yaw', 'hip_yaw')
HIP_X, HIP_Y, HIP_YAW = (CHANNELS_3D.index(f'hip_{c}') for c in ('x', 'y', 'yaw'))
_TABLE1 = load_params(TABLE1)
_SPEED_M_S = _TABLE1.step.length_m / _TABLE1.timing.step_period_s
CORE = {'walk.lateral': True, 'walk.num_steps': 2}
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: A value received equals the core's within this (the same code on the same float times).
EXACT = 1e-9


class RawBox(list):
    """
    The serialised JointStates of a 1 kHz topic, received raw and read as messages.

    A Python subscriber that deserialises 2000 messages a second falls seconds behind on a
    loaded machine; the raw callback only appends the bytes.
    """

    def __init__(self, lock):
        super().__init__()
        self.lock = lock

    def __getitem__(self, index):
        """Return message ``index`` (a slice: a list of them)."""
        item = list.__getitem__(self, index)
        if isinstance(index, slice):
            return [deserialize_message(raw, JointState) for raw in item]
        return deserialize_message(item, JointState)

    def messages(self, first=0):
        """Return the messages from ``first`` on (copied under the lock, then read)."""
        with self.lock:
            raw = list.__getitem__(self, slice(first, None))
        return [deserialize_message(item, JointState) for item in raw]


def _subscribe_raw(client, topic):
    box = RawBox(client.lock)

    def cb(raw):
        with client.lock:
            box.append(raw)
    client.node.create_subscription(JointState, topic, cb, qos(1000), raw=True)
    return box


@pytest.fixture(scope='module')
def running(ros_env_module, tmp_path_factory):
    bags = tmp_path_factory.mktemp('bags')
    log = tmp_path_factory.mktemp('node_log') / 'node.log'
    proc = start_node(ros_env_module, dict(CORE, **{'stream.rate_hz': RATE_HZ,
                                                    'record.directory': str(bags)}), log)
    client = Client(ros_env_module)
    subs = {
        'setpoints': _subscribe_raw(client, f'{NODE}/setpoints'),
        'joints': _subscribe_raw(client, f'{NODE}/joint_setpoints'),
        'hip_path': client.subscribe(Path, f'{NODE}/hip_path', 10, transient=True),
        'left_path': client.subscribe(Path, f'{NODE}/left_ankle_path', 10, transient=True),
        'right_path': client.subscribe(Path, f'{NODE}/right_ankle_path', 10, transient=True),
        'trajectory': client.subscribe(JointTrajectory, f'{NODE}/trajectory', 10,
                                       transient=True),
        'diagnostics': client.subscribe(DiagnosticArray, '/diagnostics', 100),
    }
    ok = wait_for(lambda: len(subs['setpoints']) > 200 and subs['trajectory'], 60.0)
    if not ok:
        proc.kill()
        pytest.fail('node did not stream: ' + log.read_text()[-3000:])
    yield {'proc': proc, 'client': client, 'subs': subs, 'bags': bags, 'log': log,
           'env': ros_env_module}
    stop_node(proc, client)


@pytest.fixture(scope='module')
def startup_plan():
    """Return the core's plan of the node's start-up request (walk.num_steps from x = 0)."""
    return plan_walk(load_params(TABLE1).with_overrides(CORE), start_x_m=0.0)


def _diag(running, timeout=3.0):
    box = running['subs']['diagnostics']
    n = len(box)
    wait_for(lambda: len(box) > n, timeout)
    return {kv.key: kv.value for kv in box[-1].status[0].values}


def _plan(running, goal_x):
    """Ask ``~/plan`` for ``goal_x`` (a callable: asked again at each retry)."""
    req = GetPlan.Request()
    req.start.header.frame_id = req.goal.header.frame_id = 'odom'
    req.start.pose.orientation.w = req.goal.pose.orientation.w = 1.0
    deadline = time.monotonic() + 10.0   # a busy refusal is retried, as a client would
    while True:
        req.goal.pose.position.x = float(goal_x() if callable(goal_x) else goal_x)
        plan = running['client'].call(GetPlan, f'{NODE}/plan', req).plan
        if plan.poses or time.monotonic() > deadline:
            return plan
        time.sleep(0.3)


def _set(running, name, value):
    res = running['client'].call(SetParameters, f'{NODE}/set_parameters',
                                 SetParameters.Request(parameters=[param_msg(name, value)]))
    return res.results[0]


def _arrays(msgs):
    stamps = np.array([stamp_ns(m) for m in msgs], dtype=np.int64)
    return (stamps, np.array([m.position for m in msgs]), np.array([m.velocity for m in msgs]))


def _hip_x(running):
    """
    Return about where the hip is now: at most ahead of the last sample received.

    A Python subscriber of two 1 kHz topics can be seconds behind on a busy machine: the last
    sample is moved on by its age at the walk's top speed (a step length per step period).
    """
    last = running['subs']['setpoints'][-1]
    age_s = max(0.0, (time.time_ns() - stamp_ns(last)) * 1e-9)
    return last.position[HIP_X] + age_s * _SPEED_M_S


def _bag_of_walk(running, start_ns, timeout_s=60.0):
    """Return the closed bag of the walk whose first sample is ``start_ns`` (waits for it)."""
    def find():
        for bag in _closed_bags(running):
            with BagReader(bag) as reader:
                if int(reader.custom_data['gait_planner.walk_start_ns']) == start_ns:
                    return bag
        return None
    bag = wait_for(find, timeout_s, step=0.2)
    assert bag, running['log'].read_text()[-3000:]
    return bag


def _bag_streams(bag):
    """Return {topic: (stamps, positions, velocities, names)} of a bag's two setpoint topics."""
    rows = {f'{NODE}/setpoints': [], f'{NODE}/joint_setpoints': []}
    with BagReader(bag) as reader:
        for topic, _, msg in reader.messages(topics=set(rows)):
            rows[topic].append(msg)
    return {topic: _arrays(msgs) + ({tuple(m.name) for m in msgs},)
            for topic, msgs in rows.items()}


def test_streams_twelve_channels_and_twelve_joints_at_1khz_as_the_core_plans(
        running, startup_plan):
    subs = running['subs']
    start = stamp_ns(subs['trajectory'][0])  # the start-up walk's first sample
    end = start + int(round(startup_plan.duration_s * 1e9))
    assert wait_for(lambda: stamp_ns(subs['joints'][-1]) > end + 200 * PERIOD_NS, 30.0)
    for box, names, key in ((subs['setpoints'], CHANNELS_3D, ('position', 'velocity')),
                            (subs['joints'], JOINT_NAMES_3D,
                             ('joint_position', 'joint_velocity'))):
        msgs = [m for m in box.messages() if start <= stamp_ns(m) <= end + 200 * PERIOD_NS]
        assert all(tuple(m.name) == names for m in msgs)
        efforts = [m.effort for m in msgs]
        assert all(len(e) == (0 if names == CHANNELS_3D else len(JOINT_NAMES_3D)) for e in efforts)
        stamps, pos, vel = _arrays(msgs)
        # What a subscriber receives is on the 1 kHz grid of the walk's start (it may join
        # late or, a Python subscriber on a loaded machine, miss some: the bag below holds
        # every one).
        assert len(msgs) >= 500
        assert np.all(np.diff(stamps) > 0) and np.all((stamps - start) % PERIOD_NS == 0)
        s = startup_plan.sample((stamps - start) * 1e-9)
        np.testing.assert_allclose(pos, getattr(s, key[0]), rtol=0, atol=EXACT)
        np.testing.assert_allclose(vel, getattr(s, key[1]), rtol=0, atol=EXACT)
        if names == JOINT_NAMES_3D:   # the feedforward torques (N m, SPEC 16)
            np.testing.assert_allclose(efforts, s.joint_effort, rtol=1e-12, atol=1e-10)
    # The walk's bag: every sample of the walk and its tail on the grid, none skipped or twice.
    streams = _bag_streams(_bag_of_walk(running, start))
    for topic, names in ((f'{NODE}/setpoints', CHANNELS_3D),
                         (f'{NODE}/joint_setpoints', JOINT_NAMES_3D)):
        stamps, pos, vel, recorded_names = streams[topic]
        assert recorded_names == {names}
        assert stamps[0] == start and set(np.diff(stamps).tolist()) == {PERIOD_NS}
        assert stamps[-1] >= end and pos.shape[1] == len(names)
    # The hip sways over the stance foot: y is a channel that moves, not a constant.
    _, pos, _, _ = streams[f'{NODE}/setpoints']
    assert np.ptp(pos[:, HIP_Y]) > 0.02
    half = 0.5 * startup_plan.params.leg.hip_width_m
    np.testing.assert_allclose(pos[:, CHANNELS_3D.index('left_ankle_y')], half, atol=1e-12)
    np.testing.assert_allclose(pos[:, CHANNELS_3D.index('right_ankle_y')], -half, atol=1e-12)


def test_paths_carry_y_and_the_trajectory_twelve_joints(running, startup_plan):
    subs = running['subs']
    expected = startup_plan.paths()
    for box, name in ((subs['hip_path'], 'hip'), (subs['left_path'], 'left_ankle'),
                      (subs['right_path'], 'right_ankle')):
        path = box[0]
        xyz = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z]
                        for p in path.poses])
        np.testing.assert_allclose(xyz, expected[name][1], rtol=0, atol=EXACT)
        q = path.poses[len(path.poses) // 2].pose.orientation
        assert abs(q.x) < 1e-12 and abs(q.z) < 1e-12  # trunk upright, soles level: pitch only
    hip_y = [p.pose.position.y for p in subs['hip_path'][0].poses]
    assert max(hip_y) > 0.01 and min(hip_y) < -0.01   # sways to both feet
    assert {round(p.pose.position.y, 12) for p in subs['left_path'][0].poses} == {0.06}
    traj = subs['trajectory'][0]
    assert tuple(traj.joint_names) == JOINT_NAMES_3D
    t = np.array([p.time_from_start.sec + p.time_from_start.nanosec * 1e-9
                  for p in traj.points])
    s = startup_plan.sample(t)
    for field, key, slack in (('positions', 'joint_position', 'joint_velocity'),
                              ('velocities', 'joint_velocity', 'joint_acceleration')):
        got = np.array([getattr(p, field) for p in traj.points])
        assert got.shape == (len(t), 12)
        # time_from_start is rounded to 1 ns
        bound = EXACT + 1e-9 * np.abs(getattr(s, slack))
        assert np.all(np.abs(got - getattr(s, key)) <= bound)
    efforts = np.array([p.effort for p in traj.points])
    np.testing.assert_allclose(efforts, s.joint_effort, rtol=0, atol=1e-5)
    assert np.abs(efforts).max() > 5.0
    assert np.ptp(s.joint_position[:, JOINT_NAMES_3D.index('left_hip_roll')]) > 0.05


def test_takeover_mid_walk_in_3d_has_no_jump(running):
    subs = running['subs']
    first = _plan(running, _hip_x(running) + 6.0)
    assert len(first.poses), running['log'].read_text()[-2000:]
    assert wait_for(lambda: _diag(running)['state'] == 'walking', 10.0)
    time.sleep(1.5)   # past the lead-in: the hip sways
    n = len(subs['setpoints'])
    takeovers = int(_diag(running)['takeovers'])
    # 2.5 m: a 3D takeover of a step or two can leave no room in the double support for the
    # stop (refused on the exact ZMP); the goal follows the robot while a retry is needed.
    second = _plan(running, lambda: _hip_x(running) + 2.5)
    assert len(second.poses), running['log'].read_text()[-2000:]
    # the ~/plan answer is the 3D hip path: it sways in y
    assert max(abs(p.pose.position.y) for p in second.poses) > 0.005
    at = stamp_ns(second)
    assert wait_for(lambda: int(_diag(running)['takeovers']) > takeovers, 10.0)
    assert wait_for(lambda: stamp_ns(subs['joints'][-1]) > at + 300 * PERIOD_NS, 10.0)
    diag = _diag(running)
    assert int(diag['continuity_at_stamp_ns']) == at
    assert float(diag['continuity_position_jump']) < 1e-9      # y included
    assert float(diag['continuity_velocity_jump']) < 1e-9
    assert float(diag['continuity_acceleration_jump']) < 1e-6  # C2
    assert float(diag['continuity_joint_position_jump']) < 1e-9
    assert float(diag['continuity_joint_velocity_jump']) < 1e-9
    # the lateral ZMP figure of the walk streamed is reported (negative: inside by that much)
    assert float(diag['zmp_outside_support_y_m']) <= 0.005
    # What was streamed across the switch, sample for sample: the old walk's bag up to the
    # boundary, the new walk's from it (the subscriber received the same values).
    old, new = (_bag_streams(_bag_of_walk(running, stamp_ns(x))) for x in (first, second))
    for topic, width in ((f'{NODE}/setpoints', 15), (f'{NODE}/joint_setpoints', 12)):
        before, after = old[topic], new[topic]
        keep = before[0] < at
        stamps = np.concatenate([before[0][keep], after[0]])
        pos = np.vstack([before[1][keep], after[1]])
        vel = np.vstack([before[2][keep], after[2]])
        assert pos.shape[1] == width and set(np.diff(stamps).tolist()) == {PERIOD_NS}
        i = int(np.searchsorted(stamps, at))
        assert stamps[i] == at and 50 < i < len(stamps) - 50
        # Position moves by about velocity * dt across the switch, as anywhere else.
        err = np.abs(np.diff(pos, axis=0) / 1e-3 - 0.5 * (vel[1:] + vel[:-1]))
        assert np.all(err[i - 1] <= 2.0 * err[i - 40:i - 2].max(axis=0) + 1e-6)
        # No velocity jump: the change across the switch is like its neighbours'.
        dv = np.abs(np.diff(vel, axis=0))
        near = np.maximum(dv[i - 20:i - 2].max(axis=0), dv[i:i + 18].max(axis=0))
        assert np.all(dv[i - 1] <= 1.5 * near + 1e-9)
        box = subs['setpoints'] if topic == f'{NODE}/setpoints' else subs['joints']
        received = {stamp_ns(m): tuple(m.position) for m in box.messages()
                    if at - 50 * PERIOD_NS <= stamp_ns(m) <= at + 50 * PERIOD_NS}
        assert received
        rows = {int(t): tuple(p) for t, p in zip(stamps, pos)}
        assert all(rows[t] == p for t, p in received.items())
    # The y channels move through the switch (the sway goes on).
    _, pos, _ = _arrays(subs['setpoints'].messages(n))
    assert np.ptp(pos[:, HIP_Y]) > 0.01


def _closed_bags(running):
    return sorted(p for p in running['bags'].iterdir() if (p / 'metadata.yaml').exists())


def _verify(bag):
    return subprocess.run([sys.executable, '-m', 'biped_gait_planner.cli.main', 'verify',
                           str(bag)], capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, PYTHONPATH=ROOT), cwd=ROOT)


def _tampered_copy(bag, out_dir, channel, delta):
    """Copy a bag with its custom data, one setpoints value of ``channel`` changed."""
    store = get_typestore(Stores.ROS2_JAZZY)
    with BagReader(bag) as reader:
        custom = {k: v for k, v in reader.custom_data.items() if k != 'recorder'}
        topics = reader.topics
        rec = BagRecorder(out_dir, custom_data=custom)
        for name, meta in topics.items():
            rec.add_topic(name, meta.msgtype, QosSpec('reliable', 'volatile', 1000))
        changed = None
        for topic, t, raw in reader.messages(raw=True):
            if topic == f'{NODE}/setpoints' and changed is None:
                msg = store.deserialize_cdr(raw, 'sensor_msgs/msg/JointState')
                msg.position = msg.position.copy()
                msg.position[list(msg.name).index(channel)] += delta
                raw = store.serialize_cdr(msg, 'sensor_msgs/msg/JointState')
                changed = t
            rec.write(topic, t, bytes(raw))
    rec.close()
    return rec.path


def test_the_3d_bags_verify_and_a_tampered_copy_does_not(running, tmp_path):
    # the takeover walk's bag (its request starts from the boundary state, hip y included)
    def takeover_bag():
        for bag in _closed_bags(running):
            with BagReader(bag) as reader:
                request = yaml.safe_load(reader.custom_data['gait_planner.request'])
            if request['start'] is not None and request['params']['walk.lateral']:
                return bag
        return None
    assert wait_for(takeover_bag, 90.0, step=0.5), running['log'].read_text()[-3000:]
    bag = takeover_bag()
    with BagReader(bag) as reader:
        start = yaml.safe_load(reader.custom_data['gait_planner.request'])['start']
        names = {}
        for topic, _, msg in reader.messages(topics={f'{NODE}/setpoints',
                                                     f'{NODE}/joint_setpoints'}):
            names.setdefault(topic, tuple(msg.name))
    assert abs(start['hip_y'][1]) > 1e-3   # taken over while the hip swayed
    assert names == {f'{NODE}/setpoints': CHANNELS_3D, f'{NODE}/joint_setpoints': JOINT_NAMES_3D}
    for each in _closed_bags(running):
        result = _verify(each)
        assert result.returncode == 0 and result.stdout.startswith('PASS '), result.stdout
    tampered = _tampered_copy(bag, tmp_path / 'tampered', 'hip_y', 1e-6)
    result = _verify(tampered)
    assert result.returncode == 1 and result.stdout.startswith('FAIL '), result.stdout
    assert 'hip_y position' in result.stdout and '1 of ' in result.stdout


def test_a_stopped_3d_walk_is_not_taken_over_by_a_sagittal_one(running):
    client, subs = running['client'], running['subs']
    walk = _plan(running, _hip_x(running) + 2.0)
    assert len(walk.poses)
    assert wait_for(lambda: stamp_ns(subs['setpoints'][-1]) > stamp_ns(walk) + 1_500_000_000,
                    15.0)
    res = client.call(Trigger, f'{NODE}/stop', Trigger.Request())
    assert res.success and '(walking)' in res.message, res.message
    assert _set(running, 'walk.lateral', False).successful
    try:
        refused = _plan(running, _hip_x(running) + 1.0)
        assert len(refused.poses) == 0
        assert wait_for(lambda: 'cannot be taken over by a walk of the other kind' in
                        running['log'].read_text(), 5.0)
        line = [ln for ln in running['log'].read_text().splitlines()
                if 'of the other kind' in ln][-1]
        assert '[WARN]' in line and 'walk.lateral = false' in line and '~/start' in line
    finally:
        assert _set(running, 'walk.lateral', True).successful
    res = client.call(Trigger, f'{NODE}/start', Trigger.Request())
    assert res.success and 'resumed' in res.message, res.message
    n = len(subs['setpoints'])
    assert wait_for(lambda: len(subs['setpoints']) > n + 100, 10.0)
    assert tuple(subs['setpoints'][-1].name) == CHANNELS_3D


def test_turning_walk_lateral_off_starts_the_next_walk_from_the_standing_pose(running):
    subs = running['subs']
    walk = _plan(running, _hip_x(running) + 2.0)
    assert len(walk.poses)
    assert wait_for(lambda: stamp_ns(subs['setpoints'][-1]) > stamp_ns(walk) + 1_000_000_000,
                    10.0)
    assert _set(running, 'walk.lateral', False).successful
    try:
        goal_x = _hip_x(running) + 4.0  # beyond the 3D walk's goal
        sagittal = _plan(running, goal_x)
        assert len(sagittal.poses), running['log'].read_text()[-2000:]
        at = stamp_ns(sagittal)
        assert wait_for(lambda: 'no takeover across the change' in running['log'].read_text(),
                        5.0)
        assert wait_for(lambda: stamp_ns(subs['setpoints'][-1]) > at + 100 * PERIOD_NS, 20.0)
        msgs = [m for m in subs['setpoints'].messages()
                if stamp_ns(m) >= at - 100 * PERIOD_NS]
        joints = [m for m in subs['joints'].messages() if stamp_ns(m) >= at]
        before = [m for m in msgs if stamp_ns(m) < at]
        after = [m for m in msgs if stamp_ns(m) >= at]
        assert all(tuple(m.name) == CHANNELS_3D for m in before)
        assert all(tuple(m.name) == CARTESIAN_CHANNELS for m in after)
        assert all(tuple(m.name) == JOINT_NAMES for m in joints)
        # From the standing pose: the 3D walk comes to rest centred where the sagittal walk
        # starts (the last sample received may be a few ms before the end on a busy machine,
        # where the hip still moves at 5e-5 m/s; the positions below agree to 1e-6 m).
        last = before[-1]
        assert max(abs(v) for v in last.velocity) < 1e-3 and abs(last.position[HIP_Y]) < 1e-6
        np.testing.assert_allclose(after[0].position, last.position[:9], rtol=0, atol=1e-6)
        # ... at rest: what is received is the sagittal walk planned here from standing at the
        # 3D walk's end (a loaded machine may lose a sample of a 1 kHz topic, the first too:
        # each one received is compared at its own time).
        params = load_params(TABLE1).with_overrides(dict(CORE, **{'walk.lateral': False}))
        local = plan_walk(params, start_x_m=last.position[HIP_X], goal_x_m=goal_x)
        want = local.sample(np.array([(stamp_ns(m) - at) * 1e-9 for m in after]))
        assert np.abs(local.sample(np.array([0.0])).velocity).max() < 1e-9
        np.testing.assert_allclose([m.position for m in after], want.position, rtol=0,
                                   atol=1e-6)
        np.testing.assert_allclose([m.velocity for m in after], want.velocity, rtol=0,
                                   atol=1e-5)
    finally:
        assert _set(running, 'walk.lateral', True).successful


def test_replay_of_a_3d_bag_republishes_its_twelve_channels(running, ros_env):
    bag = _closed_bags(running)[0]
    with BagReader(bag) as reader:
        recorded = {stamp_ns(msg): tuple(msg.position) for _, _, msg in
                    reader.messages(topics={f'{NODE}/setpoints'})}
    client = Client(ros_env, name='replay_client')   # a domain of its own: no live node
    try:
        box = client.subscribe(JointState, f'{NODE}/setpoints')
        proc = subprocess.Popen(
            [sys.executable, '-m', 'biped_gait_planner.cli.main', 'replay', str(bag)],
            env=dict(ros_env, PYTHONPATH=ROOT), cwd=ROOT, stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT, text=True)
        try:
            assert wait_for(lambda: len(box) > 500, 60.0)
        finally:
            proc.terminate()
            proc.wait(20.0)
        with client.lock:
            got = list(box)
        assert all(tuple(m.name) == CHANNELS_3D for m in got)
        assert all(tuple(m.position) == recorded[stamp_ns(m)] for m in got)
    finally:
        client.close()


def test_a_goal_to_the_side_is_walked_to_and_a_turned_one_turned_to(running):
    # The 3D robot walks to the goal's x and y facing +x, and backwards to a goal behind:
    # what another process receives ends standing there, feet side by side about it.
    req = GetPlan.Request()
    req.start.header.frame_id = req.goal.header.frame_id = 'odom'
    req.start.pose.orientation.w = req.goal.pose.orientation.w = 1.0
    deadline = time.monotonic() + 10.0   # a busy refusal is retried, as a client would
    while True:
        goal_x = round(_hip_x(running) + 0.6, 3)
        req.goal.pose.position.x, req.goal.pose.position.y = goal_x, 0.3
        plan = running['client'].call(GetPlan, f'{NODE}/plan', req).plan
        if plan.poses or time.monotonic() > deadline:
            break
        time.sleep(0.3)
    assert plan.poses, running['log'].read_text()[-3000:]
    assert (plan.poses[-1].pose.position.x, plan.poses[-1].pose.position.y) == pytest.approx(
        (goal_x, 0.3), abs=1e-6)
    box = running['subs']['setpoints']

    def standing_at_the_goal():
        last = box[-1].position
        return abs(last[HIP_X] - goal_x) < 1e-9 and abs(last[HIP_Y] - 0.3) < 1e-9
    assert wait_for(standing_at_the_goal, 90.0), running['log'].read_text()[-3000:]
    last = box[-1].position
    left, right = CHANNELS_3D.index('left_ankle_y'), CHANNELS_3D.index('right_ankle_y')
    assert (last[left], last[right]) == pytest.approx((0.36, 0.24), abs=1e-9)
    assert f'to {goal_x:.4g} m, y = 0.3 m, ZMP margin' in running['log'].read_text()
    # A goal behind is walked to backwards (steps of at most step.max_back_m).
    req.goal.pose.position.x = back_x = round(goal_x - 0.3, 3)
    assert running['client'].call(GetPlan, f'{NODE}/plan', req).plan.poses, \
        running['log'].read_text()[-3000:]
    assert wait_for(lambda: abs(box[-1].position[HIP_X] - back_x) < 1e-9
                    and abs(box[-1].position[HIP_Y] - 0.3) < 1e-9, 90.0)
    done = f'done: standing at x = {back_x:.3f} m, y = 0.300 m'
    assert wait_for(lambda: done in running['log'].read_text(), 10.0)
    # A rotation that is not about z is refused, naming the field.
    req.goal.pose.orientation.x, req.goal.pose.orientation.w = 2 ** -0.5, 2 ** -0.5
    says = (f'goal.pose.orientation = ({2 ** -0.5!r}, 0.0, 0.0, {2 ** -0.5!r}): must be a '
            'rotation about z')
    n = running['log'].read_text().count(says)
    assert len(running['client'].call(GetPlan, f'{NODE}/plan', req).plan.poses) == 0
    assert wait_for(lambda: running['log'].read_text().count(says) > n, 5.0)
    # A goal turned by a quarter about z is walked to: the robot turns in place to it, and
    # what another process receives (setpoints, odometry, the answer's path) ends turned.
    odom = running['client'].subscribe(Odometry, f'{NODE}/odom', 100)
    req.goal.pose.orientation.x = 0.0
    req.goal.pose.orientation.z = req.goal.pose.orientation.w = 2 ** -0.5
    plan = running['client'].call(GetPlan, f'{NODE}/plan', req).plan
    assert plan.poses, running['log'].read_text()[-3000:]
    q = plan.poses[-1].pose.orientation
    assert (q.x, q.y, q.z, q.w) == pytest.approx((0.0, 0.0, 2 ** -0.5, 2 ** -0.5), abs=1e-9)
    assert wait_for(lambda: abs(box[-1].position[HIP_YAW] - math.pi / 2) < 1e-9
                    and abs(box[-1].position[HIP_X] - back_x) < 1e-9
                    and abs(box[-1].position[HIP_Y] - 0.3) < 1e-9, 90.0), \
        running['log'].read_text()[-3000:]
    last = box[-1].position
    feet = [last[CHANNELS_3D.index(f'{side}_foot_yaw')] for side in ('left', 'right')]
    assert feet == pytest.approx([math.pi / 2] * 2, abs=1e-9)
    assert (last[HIP_X], last[HIP_Y]) == pytest.approx((back_x, 0.3), abs=1e-9)
    assert wait_for(lambda: odom and abs(odom[-1].pose.pose.orientation.z - 2 ** -0.5) < 1e-9,
                    10.0)
    assert f'yaw = {math.pi / 2:.4g} rad' in running['log'].read_text()
    # From there the robot walks on along its heading: 0.5 m ahead of it is +y in the world.
    req.goal.pose.position.y = 0.8
    assert running['client'].call(GetPlan, f'{NODE}/plan', req).plan.poses, \
        running['log'].read_text()[-3000:]
    assert wait_for(lambda: abs(box[-1].position[HIP_Y] - 0.8) < 1e-9, 90.0), \
        running['log'].read_text()[-3000:]
    last = box[-1].position
    assert (last[HIP_X], last[HIP_YAW]) == pytest.approx((back_x, math.pi / 2), abs=1e-9)
    done = f'done: standing at x = {back_x:.3f} m, y = 0.800 m'
    assert wait_for(lambda: done in running['log'].read_text(), 10.0)
