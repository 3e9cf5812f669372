"""
What a ~/plan request may ask of the walk session: the goal's rules and the planner's arguments.

:class:`RequestError` is a request the session cannot plan (its message names the field or
the rule); :func:`plan_arguments` the goal x to plan (:func:`check_goal`) and the y and yaw
arguments of :func:`~..core.planner.plan_walk` (none for a walk along x, whose requests stay
as they were), :func:`check_facing` the refusal of a takeover while the front foot lands
turned.
"""

import math

from ..core.frame import to_world_xy
from ..core.params import MAX_REQUEST_STEPS, MAX_STEPS


class RequestError(ValueError):
    """A plan request that cannot be planned (the message names field or rule)."""


def sideways(start_y, goal_y) -> bool:
    """Return whether a 3D walk from ``start_y`` (None: 0) must side-step to ``goal_y``."""
    return goal_y is not None and abs(goal_y - (start_y or 0.0)) > 1e-9


def plan_arguments(start, goal_x, goal_y, yaw, params, max_steps=None,
                   takeover=False, strides=None) -> tuple:
    """
    Return the goal x to plan (:func:`check_goal`) and the planner's y and yaw arguments.

    ``start``: the world (x, y, heading) the walk starts from (the request's from rest, the
    standing robot's, or at a takeover the hip x, the feet's middle y and the running walk's
    frame); ``goal_y`` None keeps the start's y; ``yaw`` the goal heading. A walk along x gets
    no y or yaw arguments (its requests as before); one that starts turned always gets its
    goal's y and yaw. ``takeover``: the start's y and heading are the boundary's, not passed.
    ``strides``: a velocity walk's commands (:func:`~..core.velocity.plan_velocity_walk`),
    which has no goal: the goal x is None and only the start pose is passed.
    """
    start_x, start_y, heading = start
    if strides is not None:
        pose = {} if takeover else {'start_y_m': start_y, 'start_yaw_rad': heading}
        return None, {'strides': list(strides)} | {k: float(v) for k, v in pose.items() if v}
    turns = abs(math.remainder(yaw - heading, 2.0 * math.pi)) > 1e-9
    goal_x = check_goal(start_x, goal_x, params, max_steps, sideways(start_y, goal_y) or turns)
    kwargs = {} if takeover or abs(start_y) <= 1e-9 else {'start_y_m': start_y}
    if heading and goal_x is not None:
        kwargs |= {'goal_y_m': start_y if goal_y is None else goal_y, 'goal_yaw_rad': yaw}
    elif sideways(start_y, goal_y):
        kwargs['goal_y_m'] = goal_y
    if yaw:
        kwargs['goal_yaw_rad'] = float(yaw)
    if heading and not takeover:
        kwargs['start_yaw_rad'] = float(heading)
    return goal_x, kwargs


def standing_pose(base) -> tuple:
    """Return the hip's (x, y, heading) a walk (a Segment) ends standing at (world)."""
    row, channels = base.final_row[0], base.plan.channels
    return tuple(float(row[channels.index(n)]) if n in channels else 0.0
                 for n in ('hip_x', 'hip_y', 'hip_yaw'))


def takeover_start(boundary) -> tuple:
    """Return the hip x and the feet's middle y (world) of a takeover state."""
    feet_y = (boundary.rear.y_m, boundary.front.y_m)
    middle = 0.0 if None in feet_y else 0.5 * (feet_y[0] + feet_y[1])
    x, y = to_world_xy(boundary.heading_rad, float(boundary.hip_x[0]), middle)
    return float(x), float(y)


def check_facing(boundary) -> None:
    """
    Refuse a takeover whose front foot is still turned (RequestError, naming it).

    :meth:`~biped_gait_planner.core.boundary.BoundaryState.facing` turns a state into the
    frame of its front foot once that foot stands flat (the rear foot may be turned in it:
    the new walk's first swing turns it); a front foot still rolling onto its sole keeps
    its heading, and a walk to a goal cannot start facing +x from it.
    """
    yaw = abs(boundary.front.yaw_rad or 0.0)
    if yaw > 1e-9:
        raise RequestError(f'its front foot is turned by {yaw:.4g} rad and not yet flat at the '
                           f'takeover t = {boundary.time_s:.3f} s: a walk takes over from a '
                           'front foot that stands flat; ask again at the next step')


def check_goal(start_x, goal_x, params, max_steps=None, sideways=False):
    """Return the goal x to plan (None: walk.num_steps steps), or raise RequestError."""
    limit = MAX_STEPS if max_steps is None else min(max_steps, MAX_STEPS)
    if sideways and (goal_x is None or abs(goal_x - start_x) <= 1e-9):
        return start_x   # a walk to the side (the goal's x is the start's)
    if goal_x is None or abs(goal_x - start_x) <= 1e-9:
        if params.walk.num_steps > limit:
            raise RequestError(
                f'walk.num_steps = {params.walk.num_steps}: a request may need at most '
                f'{MAX_REQUEST_STEPS} = {limit} steps (planning more would hold the '
                'answer for seconds)')
        return None
    back = goal_x < start_x - 1e-9
    if back and not params.walk.lateral:
        raise RequestError(f'goal.pose.position.x = {goal_x!r}: is behind the start '
                           f'x = {start_x:.6g} (the planar robot, walk.lateral false, walks '
                           'forward only)')
    name, length = ('step.max_back_m', params.step.max_back_m) if back else (
        'step.length_m', params.step.length_m)
    ratio = abs(goal_x - start_x) / length if length > 0.0 else math.inf
    steps = math.ceil(ratio - 1e-9) if math.isfinite(ratio) else math.inf
    if steps > limit:
        which = (f'the maximum {MAX_STEPS}' if steps > MAX_STEPS else
                 f'{MAX_REQUEST_STEPS} = {limit}, the most a request may need')
        raise RequestError(f'goal.pose.position.x = {goal_x!r}: needs {steps:g} steps of '
                           f'{name} = {length:g} from x = {start_x:.6g}'
                           + (' (behind: walked backwards)' if back else '')
                           + f', more than {which}')
    return goal_x


def lateral_change(plan, params):
    """Return how walk.lateral differs between a streamed plan and the next one, or None."""
    was = getattr(plan, 'lateral', None) is not None
    if was == params.walk.lateral:
        return None
    return (f'walk.lateral = {str(params.walk.lateral).lower()}: the walk streamed was planned '
            f'with walk.lateral = {str(was).lower()}')
