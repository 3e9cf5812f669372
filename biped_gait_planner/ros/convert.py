"""Conversions between the planning core's arrays and ROS messages."""

import math

from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, Pose, PoseStamped, Quaternion, TransformStamped
from nav_msgs.msg import Path
import numpy as np
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from ..core.handoff import trajectory_points
from ..core.pelvis import pelvis_pose

PATH_TOPICS = {'hip': 'hip_path', 'left_ankle': 'left_ankle_path',
               'right_ankle': 'right_ankle_path'}


def time_msg(stamp_ns: int) -> Time:
    """Return a builtin_interfaces/Time for an integer nanosecond stamp."""
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def duration_msg(offset_ns: int) -> Duration:
    """Return a builtin_interfaces/Duration for a non-negative nanosecond offset."""
    sec, nanosec = divmod(int(offset_ns), 1_000_000_000)
    return Duration(sec=sec, nanosec=nanosec)


def quaternion_pitch(q) -> float:
    """Return the pitch of a quaternion that rotates about +y only (as in :func:`path_msg`)."""
    return 2.0 * math.atan2(q.y, q.w)


def _direct_slots(*classes) -> bool:
    """Return True if the generated message classes keep each field in slot ``_<field>``."""
    return all({'_check_fields'} | {f'_{name}' for name in cls.get_fields_and_field_types()}
               <= set(cls.__slots__) for cls in classes)


# Building a pose through the generated constructors costs about 13 us (six objects, default
# values, property setters); writing the slots directly costs about 1 us and serialises to
# the same bytes (test_convert). Used when the generated classes have the usual slots.
_FAST_POSES = _direct_slots(PoseStamped, Pose, Point, Quaternion)


def path_msg(points, pitch, frame_id: str, stamp_ns: int, yaw=None) -> Path:
    """
    Return a nav_msgs/Path of (n, 3) ``points`` turned by ``yaw`` and pitched by ``pitch``.

    The orientations are the pelvis's quaternions (:func:`~..core.pelvis.pelvis_pose`;
    ``yaw`` None: 0). Every pose shares the path's header object (frame and stamp).
    """
    path = Path()
    path.header.frame_id = frame_id
    path.header.stamp = time_msg(stamp_ns)
    header = path.header
    xyz = np.asarray(points, dtype=float).tolist()
    pitch = np.asarray(pitch, dtype=float)
    turn = np.zeros(len(pitch)) if yaw is None else np.asarray(yaw, dtype=float)
    quats = np.column_stack(pelvis_pose(0.0, 0.0, 0.0, pitch, np, turn)[3:]).tolist()
    path.poses = (_poses_direct if _FAST_POSES else _poses_generated)(header, xyz, quats)
    return path


def _poses_direct(header, xyz, quats):
    new = object.__new__
    poses = []
    for (x, y, z), (qx, qy, qz, qw) in zip(xyz, quats):
        point = new(Point)
        point._check_fields, point._x, point._y, point._z = False, x, y, z
        quat = new(Quaternion)
        quat._check_fields, quat._x, quat._y, quat._z, quat._w = False, qx, qy, qz, qw
        pose = new(Pose)
        pose._check_fields, pose._position, pose._orientation = False, point, quat
        stamped = new(PoseStamped)
        stamped._check_fields, stamped._header, stamped._pose = False, header, pose
        poses.append(stamped)
    return poses


def _poses_generated(header, xyz, quats):
    return [PoseStamped(header=header, pose=Pose(position=Point(x=x, y=y, z=z),
                                                 orientation=Quaternion(x=qx, y=qy, z=qz,
                                                                        w=qw)))
            for (x, y, z), (qx, qy, qz, qw) in zip(xyz, quats)]


def plan_paths(plan, frame_id: str, stamp_ns: int) -> dict:
    """Return {'hip_path': Path, ...} from ``plan.paths()`` (name -> (t, xyz, pitch, yaw))."""
    paths = plan.paths()
    out = {}
    for name, topic in PATH_TOPICS.items():
        points, pitch, yaw = paths[name][1:]
        out[topic] = path_msg(points, pitch, frame_id, stamp_ns, yaw)
    return out


def trajectory_msg(plan, frame_id: str, start_stamp_ns: int, points=None) -> JointTrajectory:
    """
    Return the JointTrajectory of a plan's joints, stamped at its first sample.

    The joints are ``plan.joint_names``: six for a sagittal walk, twelve for a 3D one; each
    point carries their positions, velocities, accelerations and feedforward efforts.

    The points are the core's ros2_control hand-off (:func:`trajectory_points`): cubic Hermite
    interpolation between them stays within 1e-3 rad of the plan, quintic within 1e-4 rad.
    ``points``: those of :func:`trajectory_points` if already computed (in a worker process).
    """
    points = trajectory_points(plan) if points is None else points
    msg = JointTrajectory()
    msg.header.frame_id = frame_id
    msg.header.stamp = time_msg(start_stamp_ns)
    msg.joint_names = list(points.joint_names)
    out = []
    for t, q, v, a, e in zip(points.times_s.tolist(), points.positions.tolist(),
                             points.velocities.tolist(), points.accelerations.tolist(),
                             points.efforts.tolist()):
        point = JointTrajectoryPoint()
        point.positions = q
        point.velocities = v
        point.accelerations = a
        point.effort = e
        point.time_from_start = duration_msg(int(round(t * 1e9)))
        out.append(point)
    msg.points = out
    return msg


def pelvis_transform(frame_id: str, stamp_ns: int, hip_x_m: float, hip_z_m: float,
                     hip_pitch_rad: float, hip_y_m: float = 0.0,
                     hip_yaw_rad: float = 0.0) -> TransformStamped:
    """
    Return the transform ``frame_id`` -> ``pelvis`` of the URDF: the hip point, turned, pitched.

    ``hip_y_m`` and ``hip_yaw_rad`` are a 3D walk's (0 for a sagittal walk). The pose is
    :func:`~biped_gait_planner.core.pelvis.pelvis_pose`, as ``~/odom``'s.
    """
    tf = TransformStamped()
    tf.header.frame_id = frame_id
    tf.header.stamp = time_msg(stamp_ns)
    tf.child_frame_id = 'pelvis'
    pose = pelvis_pose(float(hip_x_m), float(hip_y_m), float(hip_z_m), float(hip_pitch_rad),
                       yaw=float(hip_yaw_rad))
    t, r = tf.transform.translation, tf.transform.rotation
    t.x, t.y, t.z, r.x, r.y, r.z, r.w = pose
    return tf


def status_msg(name: str, level: int, message: str, values: dict,
               hardware_id: str = 'gait_planner') -> DiagnosticStatus:
    """Return a DiagnosticStatus with ``values`` as key/value strings."""
    status = DiagnosticStatus()
    status.level = bytes([level]) if isinstance(level, int) else level
    status.name = name
    status.message = message
    status.hardware_id = hardware_id
    status.values = [KeyValue(key=str(k), value=_fmt(v)) for k, v in values.items()]
    return status


def _fmt(value) -> str:
    if isinstance(value, float):
        return f'{value:.6g}'
    return str(value)
