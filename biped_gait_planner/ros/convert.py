"""Conversions between the planning core's arrays and ROS messages."""

import math

from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
import numpy as np
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from ..core.handoff import trajectory_points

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


def stamp_ns_of(msg_time) -> int:
    """Return the integer nanoseconds of a builtin_interfaces/Time."""
    return msg_time.sec * 1_000_000_000 + msg_time.nanosec


def pitch_quaternion(pitch_rad: float):
    """Return (x, y, z, w) of a rotation by ``pitch_rad`` about +y (SPEC 1)."""
    half = 0.5 * float(pitch_rad)
    return 0.0, math.sin(half), 0.0, math.cos(half)


def quaternion_pitch(q) -> float:
    """Return the pitch of a quaternion made by :func:`pitch_quaternion`."""
    return 2.0 * math.atan2(q.y, q.w)


def path_msg(points, pitch, frame_id: str, stamp_ns: int) -> Path:
    """Return a nav_msgs/Path of (n, 3) ``points`` with ``pitch`` (n,) as quaternions."""
    path = Path()
    path.header.frame_id = frame_id
    path.header.stamp = time_msg(stamp_ns)
    stamp = path.header.stamp
    poses = []
    for (x, y, z), p in zip(np.asarray(points, dtype=float).tolist(),
                            np.asarray(pitch, dtype=float).tolist()):
        pose = PoseStamped()
        pose.header.frame_id = frame_id
        pose.header.stamp = stamp
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = x, y, z
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = pitch_quaternion(p)
        poses.append(pose)
    path.poses = poses
    return path


def plan_paths(plan, frame_id: str, stamp_ns: int) -> dict:
    """Return {'hip_path': Path, ...} from ``plan.paths()`` (name -> (t, xyz, pitch))."""
    paths = plan.paths()
    out = {}
    for name, topic in PATH_TOPICS.items():
        points, pitch = paths[name][-2:]
        out[topic] = path_msg(points, pitch, frame_id, stamp_ns)
    return out


def trajectory_msg(plan, frame_id: str, start_stamp_ns: int) -> JointTrajectory:
    """
    Return the six-joint JointTrajectory of a plan, stamped at its first sample.

    The points are the core's ros2_control hand-off (:func:`trajectory_points`): cubic Hermite
    interpolation between them stays within 1e-3 rad of the plan, quintic within 1e-4 rad.
    """
    points = trajectory_points(plan)
    msg = JointTrajectory()
    msg.header.frame_id = frame_id
    msg.header.stamp = time_msg(start_stamp_ns)
    msg.joint_names = list(points.joint_names)
    out = []
    for t, q, v, a in zip(points.times_s.tolist(), points.positions.tolist(),
                          points.velocities.tolist(), points.accelerations.tolist()):
        point = JointTrajectoryPoint()
        point.positions = q
        point.velocities = v
        point.accelerations = a
        point.time_from_start = duration_msg(int(round(t * 1e9)))
        out.append(point)
    msg.points = out
    return msg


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
