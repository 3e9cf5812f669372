"""The message conversions of the node: paths built fast serialise like the generated ones."""

import math
import pathlib

from biped_gait_planner.core.params import GaitParams
from biped_gait_planner.core.planner import plan_walk
from biped_gait_planner.core.walk import CARTESIAN_CHANNELS
from biped_gait_planner.ros import convert
from nav_msgs.msg import Path
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message


def _plan_path(fast, monkeypatch):
    monkeypatch.setattr(convert, '_FAST_POSES', fast)
    points, pitch, yaw = plan_walk(GaitParams()).paths()['left_ankle'][1:]
    return points, pitch, convert.path_msg(points, pitch, 'odom', 1_234_567_890_123, yaw)


def test_direct_slots_give_the_same_message_as_the_generated_constructors(monkeypatch):
    assert convert._FAST_POSES, 'the generated classes changed: the fast path is off'
    _, _, fast = _plan_path(True, monkeypatch)
    _, _, slow = _plan_path(False, monkeypatch)
    assert len(fast.poses) > 100
    assert fast == slow  # field by field
    # Serialised and read back (rclpy's padding bytes are uninitialised: compare messages).
    assert deserialize_message(serialize_message(fast), Path) == slow


def test_path_poses_carry_the_points_pitch_frame_and_stamp(monkeypatch):
    points, pitch, msg = _plan_path(True, monkeypatch)
    back = deserialize_message(serialize_message(msg), Path)
    assert back.header.frame_id == 'odom'
    assert (back.header.stamp.sec, back.header.stamp.nanosec) == (1234, 567_890_123)
    xyz = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z]
                    for p in back.poses])
    assert np.allclose(xyz, points, atol=0.0, rtol=0.0)
    got = np.array([convert.quaternion_pitch(p.pose.orientation) for p in back.poses])
    assert np.allclose(got, pitch, atol=1e-12)
    assert all(p.header.frame_id == 'odom' and p.header.stamp == back.header.stamp
               for p in back.poses)
    q = back.poses[len(back.poses) // 2].pose.orientation
    assert q.x == 0.0 and q.z == 0.0 and math.isclose(q.y ** 2 + q.w ** 2, 1.0)


def test_path_poses_of_a_turning_walk_carry_its_heading():
    points, pitch, yaw = plan_walk(GaitParams(), goal_x_m=0.0, goal_yaw_rad=math.pi / 2).paths()[
        'hip'][1:]
    msg = convert.path_msg(points, pitch, 'odom', 0, yaw)
    q = msg.poses[-1].pose.orientation
    assert (q.x, q.y, q.z, q.w) == pytest.approx((0.0, 0.0, 2 ** -0.5, 2 ** -0.5), abs=1e-12)
    got = [2.0 * math.atan2(p.pose.orientation.z, p.pose.orientation.w) for p in msg.poses]
    np.testing.assert_allclose(got, yaw, atol=1e-12)   # the pelvis never pitches in a turn


def test_direct_slots_check_refuses_a_class_without_them():
    class Odd:
        __slots__ = ['x']

        @classmethod
        def get_fields_and_field_types(cls):
            return {'x': 'double'}
    assert not convert._direct_slots(Odd)


def test_the_pelvis_transform_puts_the_urdf_pelvis_at_the_planned_hip():
    import yourdfpy
    plan = plan_walk(GaitParams())
    s = plan.at_time(1.3)
    hip = [float(s.position[0][CARTESIAN_CHANNELS.index(c)])
           for c in ('hip_x', 'hip_z', 'hip_pitch')]
    tf = convert.pelvis_transform('odom', 1_500_000_123, *hip)
    assert tf.header.frame_id == 'odom' and tf.child_frame_id == 'pelvis'
    assert tf.header.stamp.sec == 1 and tf.header.stamp.nanosec == 500_000_123
    t, q = tf.transform.translation, tf.transform.rotation
    assert (t.x, t.y, t.z) == (hip[0], 0.0, hip[1])
    assert math.isclose(convert.quaternion_pitch(q), hip[2], abs_tol=1e-12)
    assert math.isclose(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2, 1.0)
    # the URDF's root link is the pelvis the transform names
    root = pathlib.Path(__file__).resolve().parents[1]
    urdf = yourdfpy.URDF.load(str(root / 'urdf' / 'biped_sagittal.urdf'),
                              load_meshes=False)
    assert urdf.base_link == 'pelvis'


def test_the_pelvis_transform_of_a_3d_walk_carries_the_hip_sway():
    import yourdfpy
    from biped_gait_planner.core.pelvis import hip_columns
    plan = plan_walk(GaitParams().with_overrides({'walk.lateral': True, 'walk.num_steps': 2}))
    sagittal = plan_walk(GaitParams().with_overrides({'walk.num_steps': 2,
                                                      'walk.lateral': False}))
    ix, column, iz, ip, iyaw = hip_columns(plan.channels)
    assert column == plan.channels.index('hip_y') and iyaw == plan.channels.index('hip_yaw')
    assert hip_columns(sagittal.channels) == (ix, None, iz, ip, None)  # 3D channels come last
    row = plan.at_time(1.3).position[0]
    assert abs(row[column]) > 1e-3   # swaying at that time
    tf = convert.pelvis_transform('odom', 0, row[ix], row[iz], row[ip], hip_y_m=row[column])
    t = tf.transform.translation
    assert (t.x, t.y, t.z) == (row[ix], row[column], row[iz])
    root = pathlib.Path(__file__).resolve().parents[1]
    urdf = yourdfpy.URDF.load(str(root / 'urdf' / 'biped.urdf'), load_meshes=False)
    assert urdf.base_link == 'pelvis'
