"""
The ~/plan request as the node reads it: which start, which goal, and how the log names it.

An empty start (no frame, position zero) means "from where the robot is"; a start or goal
in another frame than ``stream.frame_id``, or not finite, is refused naming the field. The walk
runs along +x: until walking in the plane comes (SPEC 16), a start or goal off the x axis
(``position.y``) or turned (an orientation other than the identity) is refused naming the
field, rather than walked to its x alone. ``position.z`` is not read: the terrain sets the
height.
"""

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
    """Refuse a pose off the x axis or turned, naming the field (the walk runs along +x)."""
    p, o = pose_stamped.pose.position, pose_stamped.pose.orientation
    # The planar robot (walk.lateral false) will never leave the x axis; the 3D walk does not
    # yet.
    why = ('walk.lateral is false: the planar robot walks along x only' if not lateral else
           'the walk runs along x; goals off the x axis are not walked to yet')
    if abs(p.y) > AXIS_TOLERANCE:
        raise RequestError(f'{label}.pose.position.y = {p.y!r}: must be 0 ({why})')
    if max(abs(o.x), abs(o.y), abs(o.z)) > AXIS_TOLERANCE:
        why = ('walk.lateral is false: the planar robot faces +x' if not lateral else
               'the walk faces +x, headings are not walked to yet')
        raise RequestError(f'{label}.pose.orientation = ({o.x!r}, {o.y!r}, {o.z!r}, {o.w!r}): '
                           f'must be the identity rotation (x = y = z = 0; {why})')


def start_and_goal(request, frame_id: str, lateral: bool = True):
    """
    Return (start x or None, goal x or None) of a GetPlan request, or raise RequestError.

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
    start_x = None if is_empty(request.start) else float(request.start.pose.position.x)
    goal_x = float(request.goal.pose.position.x)
    both_empty = start_x is None and is_empty(request.goal)
    return start_x, (None if goal_x == start_x or both_empty else goal_x)


def request_text(request) -> str:
    """Return a GetPlan request as the log names it: ``start x = 0 (odom), goal x = 5``."""
    def one(label, pose):
        if is_empty(pose):
            return f'{label} empty'
        frame = f' ({pose.header.frame_id})' if pose.header.frame_id else ''
        return f'{label} x = {pose.pose.position.x:.6g}{frame}'
    return f"{one('start', request.start)}, {one('goal', request.goal)}"
