"""
The ~/plan request as the node reads it: which start, which goal, and how the log names it.

An empty start (no frame, position zero) means "from where the robot is"; a start or goal
in another frame than ``stream.frame_id``, or not finite, is refused naming the field. The 3D
robot walks from the start's heading to the goal's x and y, side-stepping, and there turns in
place to the goal's heading (the yaws: each orientation must be a unit rotation about z; a
rotation not about z is refused naming the field). The planar robot (``walk.lateral`` false)
refuses a pose off the x axis or turned.
``position.z`` is not read: the terrain sets the height.
"""

from dataclasses import dataclass

import math

from ..stream.session import RequestError

#: How far off the x axis (m), and how far from the identity rotation (quaternion x, y, z), a
#: pose may be and still be read as on the axis, facing +x (float noise of a caller's maths).
AXIS_TOLERANCE = 1e-9


def _finite(pose_stamped) -> bool:
    p, o = pose_stamped.pose.position, pose_stamped.pose.orientation
    return all(math.isfinite(v) for v in (p.x, p.y, p.z, o.x, o.y, o.z, o.w))


def is_empty(pose_stamped) -> bool:
    """Return True for a pose left as constructed: no frame, position zero (any rotation)."""
    p = pose_stamped.pose.position
    return pose_stamped.header.frame_id == '' and not any((p.x, p.y, p.z))


def _check_on_axis(label: str, pose_stamped, lateral: bool) -> None:
    """Refuse a pose the walk cannot stand at, naming the field (see the module)."""
    p, o = pose_stamped.pose.position, pose_stamped.pose.orientation
    if abs(p.y) > AXIS_TOLERANCE and not lateral:
        raise RequestError(f'{label}.pose.position.y = {p.y!r}: must be 0 (walk.lateral is '
                           'false: the planar robot walks along x only)')
    turned = abs(o.z) > AXIS_TOLERANCE
    if max(abs(o.x), abs(o.y)) > AXIS_TOLERANCE or (turned and not lateral):
        why = ('walk.lateral is false: the planar robot faces +x' if not lateral else
               'the robot turns about z only')
        rule = ('the identity rotation (x = y = z = 0' if not lateral else
                'a rotation about z (x = y = 0')
        raise RequestError(f'{label}.pose.orientation = ({o.x!r}, {o.y!r}, {o.z!r}, {o.w!r}): '
                           f'must be {rule}; {why})')
    norm = math.sqrt(o.x * o.x + o.y * o.y + o.z * o.z + o.w * o.w)
    if turned and abs(norm - 1.0) > 1e-6:
        raise RequestError(f'{label}.pose.orientation = ({o.x!r}, {o.y!r}, {o.z!r}, {o.w!r}): '
                           f'must be a unit quaternion (its norm is {norm:.6g})')


def yaw_of(pose_stamped) -> float:
    """Return the heading (rad, in (-pi, pi]) of a pose's rotation about z (0 facing +x)."""
    o = pose_stamped.pose.orientation
    if abs(o.z) <= AXIS_TOLERANCE:
        return 0.0
    return math.atan2(2.0 * o.w * o.z, o.w * o.w - o.z * o.z)


@dataclass(frozen=True)
class PlanRequest:
    """
    A ~/plan request as the session plans it.

    ``start_x_m`` / ``start_y_m``: None when the start is left empty (from where the robot
    is); ``goal_x_m``: None to plan ``walk.num_steps`` steps ahead (``goal_y_m`` is then None
    too: the walk keeps its y); ``goal_yaw_rad`` the heading to turn to at the goal,
    ``start_yaw_rad`` the start's (read when the robot starts from rest).
    """

    start_x_m: float | None
    goal_x_m: float | None
    start_y_m: float | None = None
    goal_y_m: float | None = None
    goal_yaw_rad: float = 0.0
    start_yaw_rad: float = 0.0

    @property
    def side(self) -> tuple:
        """Return what the session reads besides the x's: start y, goal y, goal and start yaw."""
        return self.start_y_m, self.goal_y_m, self.goal_yaw_rad, self.start_yaw_rad


def start_and_goal(request, frame_id: str, lateral: bool = True) -> PlanRequest:
    """
    Return the :class:`PlanRequest` of a GetPlan request, or raise RequestError.

    The start is None when left empty; the goal is None (plan ``walk.num_steps`` steps) when
    it equals the start, or when both are empty. ``lateral``: ``walk.lateral`` (the refusal
    of a pose off the x axis names it when false).
    """
    for label, pose in (('start', request.start), ('goal', request.goal)):
        if pose.header.frame_id not in ('', frame_id):
            raise RequestError(f'{label}.header.frame_id = {pose.header.frame_id!r}: '
                               f'must be stream.frame_id ({frame_id!r}) or empty')
        if not _finite(pose):
            p = pose.pose.position
            raise RequestError(f'{label}.pose = ({p.x!r}, {p.y!r}, {p.z!r}, ...): must be '
                               'finite (no NaN or inf)')
        _check_on_axis(label, pose, lateral)
    start = None if is_empty(request.start) else request.start.pose.position
    goal = request.goal.pose.position
    start_x, start_y = (None, None) if start is None else (float(start.x), float(start.y))
    yaw, start_yaw = yaw_of(request.goal), (0.0 if start is None else yaw_of(request.start))
    if yaw == start_yaw and (start_x is None and is_empty(request.goal)
                             or (goal.x, goal.y) == (start_x, start_y)):
        return PlanRequest(start_x, None, start_y, start_yaw_rad=start_yaw)
    return PlanRequest(start_x, float(goal.x), start_y, float(goal.y), yaw, start_yaw)


def request_text(request) -> str:
    """Return a GetPlan request as the log names it: ``start x = 0 (odom), goal x = 5``."""
    def one(label, pose):
        if is_empty(pose):
            return f'{label} empty'
        frame = f' ({pose.header.frame_id})' if pose.header.frame_id else ''
        p, yaw = pose.pose.position, yaw_of(pose)
        return (f'{label} x = {p.x:.6g}' + (f', y = {p.y:.6g}' if p.y else '')
                + (f', yaw = {yaw:.6g} rad' if yaw else '') + frame)
    return f"{one('start', request.start)}, {one('goal', request.goal)}"
