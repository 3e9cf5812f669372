"""
``~/odom`` of the node, as its own process, received over DDS in this process (SPEC 16).

One node per walk kind: the sagittal walk at 200 Hz with the default odom rate (50 Hz: every
4th sample), the 3D walk at 250 Hz with odom at 125 Hz (every 2nd). Each plans one walk over
``~/plan`` from rest and records it. The odom received must lie on its grid (walk start + j n /
rate, no gap, no duplicate), each stamp a stamp of ``~/setpoints``, its pose the streamed hip of
the setpoint sample with that stamp (x, y, z, pitch) and its twist the hip velocity in the pelvis
frame; the walk's bag holds the odom and verifies, and a copy with one odom pose 1 mm off
does not. A stream.odom_rate_hz that is not > 0 is refused naming it, the stream going on as
it was; an accepted one applies to the next walk.
"""

import dataclasses
import math

from biped_gait_planner.bag.reader import BagReader
from biped_gait_planner.bag.recorder import BagRecorder
from biped_gait_planner.bag.verify import verify_bag
from harness.node import caught_up, Client, stamp_ns, start_node, stop_node, wait_for
from harness.reliability import param_msg, value_of
from nav_msgs.msg import Odometry
from nav_msgs.srv import GetPlan
import numpy as np
import pytest
from rcl_interfaces.srv import GetParameters, SetParameters
from sensor_msgs.msg import JointState

NODE = '/gait_planner'
SETPOINTS, ODOM = f'{NODE}/setpoints', f'{NODE}/odom'
#: walk kind -> (walk.lateral, stream.rate_hz, stream.odom_rate_hz or None: the default 50)
KINDS = {'sagittal': (False, 200.0, None), '3d': (True, 250.0, 125.0)}
#: The received pose and twist equal the streamed hip to this (the same floats, one rotation).
EXACT = 1e-12


def _plan(client, goal_x):
    req = GetPlan.Request()
    req.start.header.frame_id = req.goal.header.frame_id = 'odom'
    req.goal.pose.position.x = goal_x
    req.start.pose.orientation.w = req.goal.pose.orientation.w = 1.0
    return client.call(GetPlan, f'{NODE}/plan', req).plan


def _set(client, name, value):
    return client.call(SetParameters, f'{NODE}/set_parameters', SetParameters.Request(
        parameters=[param_msg(name, value)])).results[0]


def _get(client, name):
    res = client.call(GetParameters, f'{NODE}/get_parameters',
                      GetParameters.Request(names=[name]))
    return value_of(res.values[0])


@pytest.fixture(scope='module', params=sorted(KINDS))
def walk(request, ros_env_module, tmp_path_factory):
    """Start a node, plan one walk from rest, wait for its bag; return what was received."""
    lateral, rate, odom_rate = KINDS[request.param]
    bags = tmp_path_factory.mktemp('bags')
    log = tmp_path_factory.mktemp('node_log') / 'node.log'
    overrides = {'walk.lateral': lateral, 'stream.rate_hz': rate, 'walk.num_steps': 2,
                 'walk.plan_on_startup': False, 'record.tail_s': 0.3,
                 'record.directory': str(bags)}
    if odom_rate is not None:
        overrides['stream.odom_rate_hz'] = odom_rate
    proc = start_node(ros_env_module, overrides, log)
    client = Client(ros_env_module, 'odom_client')
    try:
        cart = client.subscribe(JointState, SETPOINTS, 5000)
        odom = client.subscribe(Odometry, ODOM, 5000)
        if not client.wait_for_publishers((SETPOINTS, ODOM)):
            pytest.fail('node did not start: ' + log.read_text()[-3000:])
        path = _plan(client, 0.5)
        assert path.poses, log.read_text()[-3000:]

        def closed():
            return [p for p in bags.iterdir() if (p / 'metadata.yaml').exists()]
        assert wait_for(lambda: closed() and 'closed (walk done)' in log.read_text(), 120.0,
                        step=0.2), log.read_text()[-3000:]
        (folder,) = closed()
        with BagReader(folder) as bag:
            recorded = [stamp_ns(msg) for _, _, msg in bag.messages(topics={ODOM})]
        assert wait_for(lambda: odom and stamp_ns(odom[-1]) > recorded[-1], 30.0)
        # Each odom copied has its ~/setpoints sample (published just before it).
        odom_got, cart_got = caught_up(client, odom, cart)
        yield {'client': client, 'log': log, 'bag': folder, 'recorded': recorded,
               'start_ns': stamp_ns(path), 'period_ns': int(round(1e9 / rate)),
               'every': int(round(rate / (odom_rate or 50.0))), 'rate': rate,
               'odom': odom_got, 'cart': cart_got, 'live': odom, 'lateral': lateral}
    finally:
        stop_node(proc, client)


def test_odom_arrives_on_its_grid_at_setpoint_stamps(walk):
    odom, start, step = walk['odom'], walk['start_ns'], walk['every'] * walk['period_ns']
    stamps = np.array([stamp_ns(m) for m in odom])
    # from the walk's first sample on: walk start + j n / rate, none missing, none twice
    assert stamps[0] == start and len(stamps) > 3.0e9 / step
    assert set(np.diff(stamps).tolist()) == {step}
    assert set(stamps.tolist()) <= {stamp_ns(m) for m in walk['cart']}
    assert {(m.header.frame_id, m.child_frame_id) for m in odom} == {('odom', 'pelvis')}
    assert not any(np.any(m.pose.covariance) or np.any(m.twist.covariance) for m in odom)


def test_odom_pose_and_twist_are_the_streamed_hip(walk):
    cart = {stamp_ns(m): m for m in walk['cart']}
    moving = 0
    for msg in walk['odom']:
        sample = cart[stamp_ns(msg)]
        names = list(sample.name)
        pos = {n: sample.position[names.index(n)] for n in ('hip_x', 'hip_z', 'hip_pitch')}
        vel = {n: sample.velocity[names.index(n)] for n in ('hip_x', 'hip_z', 'hip_pitch')}
        if walk['lateral']:
            pos['hip_y'], vel['hip_y'] = (sample.position[names.index('hip_y')],
                                          sample.velocity[names.index('hip_y')])
        else:
            assert 'hip_y' not in names
            pos['hip_y'] = vel['hip_y'] = 0.0
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        assert (p.x, p.y, p.z) == pytest.approx((pos['hip_x'], pos['hip_y'], pos['hip_z']),
                                                abs=EXACT)
        pitch = pos['hip_pitch']
        assert (q.x, q.y, q.z, q.w) == pytest.approx(
            (0.0, math.sin(pitch / 2), 0.0, math.cos(pitch / 2)), abs=EXACT)
        # the hip velocity in the pelvis frame (REP 105: the child frame), pitched by pitch
        c, s = math.cos(pitch), math.sin(pitch)
        v, w = msg.twist.twist.linear, msg.twist.twist.angular
        assert (v.x, v.y, v.z) == pytest.approx(
            (c * vel['hip_x'] - s * vel['hip_z'], vel['hip_y'],
             s * vel['hip_x'] + c * vel['hip_z']), abs=EXACT)
        assert (w.x, w.y, w.z) == pytest.approx((0.0, vel['hip_pitch'], 0.0), abs=EXACT)
        moving += abs(vel['hip_x']) > 0.1
    assert moving > 10   # the walk was compared while walking, not only standing


def test_the_bag_records_the_odom_and_verifies(walk):
    recorded = walk['recorded']
    assert recorded[0] == walk['start_ns']
    assert set(recorded) <= {stamp_ns(m) for m in walk['odom']}
    result = verify_bag(walk['bag'])
    assert result.ok, result.describe()
    assert result.samples_by_topic[ODOM] == len(recorded) > 0


def test_a_copy_of_the_bag_with_one_odom_pose_1_mm_off_fails_verify_naming_it(walk, tmp_path):
    seen = {}

    def change(msg):
        point = msg.pose.pose.position
        seen['x'] = point.x
        pose = dataclasses.replace(msg.pose.pose, position=dataclasses.replace(
            point, x=point.x + 1e-3))
        return dataclasses.replace(msg, pose=dataclasses.replace(msg.pose, pose=pose))

    index = len(walk['recorded']) // 2   # mid-walk
    with BagReader(walk['bag']) as bag:
        rec = BagRecorder(tmp_path, custom_data=bag.custom_data, prefix='copy')
        for name, meta in bag.topics.items():
            rec.add_topic(name, meta.msgtype, meta.qos)
        count = 0
        for topic, log_ns, data in bag.messages(raw=True):
            if topic == ODOM:
                if count == index:
                    msgtype = 'nav_msgs/msg/Odometry'
                    data = bag.typestore.serialize_cdr(
                        change(bag.typestore.deserialize_cdr(data, msgtype)), msgtype)
                count += 1
            assert rec.write(topic, log_ns, bytes(data))
    assert rec.close().dropped == 0
    result = verify_bag(rec.path)
    assert not result.ok and result.differing_values == 1, result.describe()
    diff = result.first_difference
    assert (diff.topic, diff.index, diff.channel, diff.field) == (ODOM, index, 'position.x',
                                                                  'pose')
    assert diff.recorded == seen['x'] + 1e-3 and diff.deviation == pytest.approx(1e-3)


def test_a_bad_odom_rate_is_refused_naming_it_and_a_good_one_applies_next(walk):
    client, live, rate = walk['client'], walk['live'], walk['rate']
    odom_rate = rate / walk['every']
    res = _set(client, 'stream.odom_rate_hz', -1.0)
    assert not res.successful
    assert res.reason.startswith('stream.odom_rate_hz = -1.0: must be > 0'), res.reason
    assert _get(client, 'stream.odom_rate_hz') == odom_rate
    # the node streams on, odom as before
    n = len(live)
    assert wait_for(lambda: len(live) > n + 5, 10.0)
    with walk['client'].lock:
        stamps = [stamp_ns(m) for m in live[n:]]
    assert set(np.diff(stamps).tolist()) == {walk['every'] * walk['period_ns']}
    # an accepted rate applies to the next walk: odom at every setpoint sample
    assert _set(client, 'stream.odom_rate_hz', rate).successful
    path = _plan(client, 1.0)
    assert path.poses, walk['log'].read_text()[-3000:]
    start = stamp_ns(path)
    assert wait_for(lambda: stamp_ns(live[-1]) > start + 500_000_000, 20.0)
    with walk['client'].lock:
        stamps = [stamp_ns(m) for m in live if stamp_ns(m) >= start]
    assert stamps[0] == start and set(np.diff(stamps).tolist()) == {walk['period_ns']}
