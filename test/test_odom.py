"""
``~/odom`` without a node: its bytes, its pelvis, its grid rule, and verify of odom in bags.

The bags are recorded the way the node records them: the streamer's ``Segment`` gives the
samples, the session's :func:`make_templates` packs ``~/setpoints``, ``~/joint_setpoints``
and ``~/odom`` (every n-th sample) to the same bytes the node publishes. A copy whose one odom
pose is 1 mm off, or whose one odom stamp is a setpoint sample off the odom grid, must fail
verify naming that sample.
"""

import math
from pathlib import Path

from biped_gait_planner.bag.convert import OdometryTemplate
from biped_gait_planner.bag.keys import KEY_PARAMS, KEY_RATE, KEY_REQUEST, KEY_WALK_START
from biped_gait_planner.bag.qos import QosSpec
from biped_gait_planner.bag.recorder import BagRecorder
from biped_gait_planner.bag.verify import _load_request, verify_bag
from biped_gait_planner.core.errors import ParameterError
from biped_gait_planner.core.params import GaitParams, load_params
from biped_gait_planner.core.pelvis import hip_columns, pelvis_odometry
from biped_gait_planner.core.planner import plan_walk
from biped_gait_planner.core.timegrid import odom_every
from biped_gait_planner.stream.session import make_templates
from biped_gait_planner.stream.streamer import Segment
import numpy as np
import pytest
from rosbags.typesys import get_typestore, Stores
import yaml

ROOT = Path(__file__).resolve().parents[1]
SETPOINTS = '/gait_planner/setpoints'
ODOM = '/gait_planner/odom'
START_NS = 1_800_000_000_123_456_789


@pytest.fixture(scope='module', params=[False, True], ids=['sagittal', '3d'])
def plan(request):
    """Return a 1-step walk (Table I), at 200 Hz with odom at 50 Hz (every 4th sample)."""
    params = load_params(ROOT / 'config' / 'table1.yaml').with_overrides(
        {'walk.num_steps': 1, 'walk.lateral': request.param, 'stream.rate_hz': 200.0,
         'stream.odom_rate_hz': 50.0})
    return plan_walk(params)


def _odometry(typestore, frame, stamp_ns, pose, twist):
    t = typestore.types
    sec, nanosec = divmod(stamp_ns, 10 ** 9)
    vector, point, quat = (t['geometry_msgs/msg/Vector3'], t['geometry_msgs/msg/Point'],
                           t['geometry_msgs/msg/Quaternion'])
    return t['nav_msgs/msg/Odometry'](
        header=t['std_msgs/msg/Header'](stamp=t['builtin_interfaces/msg/Time'](
            sec=sec, nanosec=nanosec), frame_id=frame),
        child_frame_id='pelvis',
        pose=t['geometry_msgs/msg/PoseWithCovariance'](pose=t['geometry_msgs/msg/Pose'](
            position=point(*pose[:3]), orientation=quat(*pose[3:])), covariance=np.zeros(36)),
        twist=t['geometry_msgs/msg/TwistWithCovariance'](twist=t['geometry_msgs/msg/Twist'](
            linear=vector(*twist[:3]), angular=vector(*twist[3:])), covariance=np.zeros(36)))


@pytest.mark.parametrize('frame', ['odom', 'map', 'world_2', 'a_longer_frame'])
def test_the_odometry_template_packs_the_typestores_bytes(frame):
    store = get_typestore(Stores.ROS2_JAZZY)
    pose = (1.25, -0.03, 0.62, 0.0, 0.01, 0.0, math.sqrt(1 - 1e-4))
    twist = (0.31, -0.02, 0.004, 0.0, -0.2, 0.0)
    packed = OdometryTemplate(frame).pack(START_NS, pose, twist)
    assert packed == bytes(store.serialize_cdr(_odometry(store, frame, START_NS, pose, twist),
                                               'nav_msgs/msg/Odometry'))
    msg = store.deserialize_cdr(packed, 'nav_msgs/msg/Odometry')
    assert msg.child_frame_id == 'pelvis' and not msg.pose.covariance.any()


def test_the_pelvis_is_the_hip_pitched_and_its_twist_is_in_the_pelvis_frame():
    p = 0.3
    # A velocity along the pelvis's own x axis (pitched p about +y: (cos p, 0, -sin p) in the
    # parent frame) is (1, 0, 0) in the pelvis frame; the pitch rate stays about y.
    pose, twist = pelvis_odometry([1.0, 2.0, p], [math.cos(p), -math.sin(p), 0.7],
                                  (0, None, 1, 2, None))
    assert pose == (1.0, 0.0, 2.0, 0.0, math.sin(p / 2), 0.0, math.cos(p / 2))
    assert twist == pytest.approx((1.0, 0.0, 0.0, 0.0, 0.7, 0.0), abs=1e-15)
    # floats (the stream) and arrays (verify) go through the same arithmetic
    rows = np.random.default_rng(3).normal(size=(5, 5))
    vel = np.random.default_rng(4).normal(size=(5, 5))
    arrays = pelvis_odometry(rows.T, vel.T, (0, 1, 2, 3, 4), trig=np)
    for i in range(5):
        floats = pelvis_odometry(rows[i].tolist(), vel[i].tolist(), (0, 1, 2, 3, 4))
        for got, want in zip(arrays, floats):
            assert [float(np.broadcast_to(v, (5,))[i]) for v in got] == list(want)


@pytest.mark.parametrize('rate, odom, n', [(100.0, 50.0, 2), (1000.0, 50.0, 20),
                                           (200.0, 200.0, 1), (100.0, 100.0 / 3, 3),
                                           # not dividing: the nearest whole n, halves up
                                           (100.0, 30.0, 3), (125.0, 50.0, 3), (30.0, 50.0, 1),
                                           (100.0, 200.0, 1), (1000.0, 0.5, 2000)])
def test_odom_is_every_nth_setpoint_sample(rate, odom, n):
    assert odom_every(rate, odom) == n


@pytest.mark.parametrize('changes', [{'stream.odom_rate_hz': 30.0},
                                     {'stream.rate_hz': 125.0}, {'stream.rate_hz': 30.0}])
def test_any_stream_rate_keeps_valid_with_the_default_odom_rate(changes):
    # A stream rate valid before ~/odom stays valid: odom takes the nearest whole n.
    assert GaitParams.from_mapping(changes).stream.odom_rate_hz == changes.get(
        'stream.odom_rate_hz', 50.0)
    with pytest.raises(ParameterError, match='stream.odom_rate_hz = 0.0: must be > 0'):
        GaitParams.from_mapping({'stream.odom_rate_hz': 0.0})


def test_a_request_stored_before_odom_keeps_its_stream_rate_valid():
    request = _load_request(yaml.safe_dump({'params': {'stream.rate_hz': 125.0,
                                                       'walk.lateral': True}}), 'bag')
    assert request['params']['stream.odom_rate_hz'] == 125.0
    GaitParams.from_mapping(request['params'])


def record(directory, plan, alter=None, extra_s=0.2):
    """Record the walk as the node does; ``alter(k, stamp, data)`` may change odom bytes."""
    stream = plan.params.stream
    seg = Segment(plan, stream.rate_hz, start_ns=START_NS)
    rec = BagRecorder(directory, custom_data={
        KEY_PARAMS: plan.params.to_yaml(),
        KEY_REQUEST: yaml.safe_dump(plan.request, sort_keys=False),
        KEY_WALK_START: str(START_NS), KEY_RATE: repr(float(stream.rate_hz))})
    rec.add_topic(SETPOINTS, 'sensor_msgs/msg/JointState', QosSpec())
    rec.add_topic(ODOM, 'nav_msgs/msg/Odometry', QosSpec())
    templates = make_templates(stream, plan)
    total = seg.num_walk_samples + int(extra_s * stream.rate_hz)
    count = 0
    for k in range(total):
        pos, vel = seg.row(k)[:2]
        stamp = seg.stamp_ns(k)
        rec.write(SETPOINTS, stamp, templates.setpoints.pack(stamp, pos, vel))
        odom = templates.odom_at(k, stamp, pos, vel)
        if alter is not None:
            stamp, odom = alter(k, stamp, odom, templates, pos, vel)
        if odom is not None:
            rec.write(ODOM, stamp, odom)
            count += 1
    assert rec.close(summary=plan.summary).dropped == 0
    return rec.path, total, count


def test_verify_passes_the_odom_of_an_honest_bag(tmp_path, plan):
    bag, total, count = record(tmp_path, plan)
    assert count == (total + 3) // 4
    result = verify_bag(bag)
    assert result.ok, result.describe()
    assert result.samples_by_topic == {SETPOINTS: total, ODOM: count}
    assert result.largest_by_topic[ODOM] < 1e-14   # the same arithmetic on the same samples
    assert result.values_compared == total * 2 * len(plan.channels) + count * 13


def test_verify_names_an_odom_pose_1_mm_off(tmp_path, plan):
    store = get_typestore(Stores.ROS2_JAZZY)
    x = hip_columns(plan.channels)[0]

    def alter(k, stamp, odom, templates, pos, vel):
        if k == 100:
            msg = store.deserialize_cdr(odom, 'nav_msgs/msg/Odometry')
            point = msg.pose.pose.position
            assert point.x == pos[x]
            pose = (point.x + 1e-3, point.y, point.z, *(getattr(msg.pose.pose.orientation, a)
                                                        for a in 'xyzw'))
            twist = [getattr(v, a) for v in (msg.twist.twist.linear, msg.twist.twist.angular)
                     for a in 'xyz']
            odom = templates.odom.pack(stamp, pose, twist)
        return stamp, odom

    bag, _, _ = record(tmp_path, plan, alter=alter)
    result = verify_bag(bag)
    assert not result.ok and result.differing_values == 1
    diff = result.first_difference
    assert (diff.topic, diff.index, diff.channel, diff.field) == (ODOM, 25, 'position.x', 'pose')
    assert diff.deviation == pytest.approx(1e-3, rel=1e-9)
    assert f'{ODOM} sample 25' in result.describe()


def test_verify_names_an_odom_stamp_off_the_odom_grid(tmp_path, plan):
    def alter(k, stamp, odom, templates, pos, vel):
        if k == 41:   # a setpoint sample, not an odom one (every 4th)
            return stamp, templates.odom.pack(stamp, *pelvis_odometry(pos, vel,
                                                                      templates.hip_columns))
        return stamp, odom

    bag, _, _ = record(tmp_path, plan, alter=alter)
    result = verify_bag(bag)
    assert not result.ok
    diff = result.first_difference
    assert (diff.topic, diff.index, diff.channel) == (ODOM, 11, 'stamp')
    assert diff.expected == START_NS + 200_000_000   # sample 40, the odom sample before
