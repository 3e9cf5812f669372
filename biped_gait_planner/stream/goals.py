"""
What a ~/plan request may ask of the walk session: the goal's rules and the planner's arguments.

:class:`RequestError` is a request the session cannot plan (its message names the field or
the rule); :func:`check_goal` the goal x to plan, :func:`planner_arguments` the y and yaw
arguments of :func:`~..core.planner.plan_walk` (none for a walk along x, whose requests stay
as they were), :func:`check_facing` the refusal of a walk from a turned robot.
"""

import math

from ..core.params import MAX_REQUEST_STEPS, MAX_STEPS


class RequestError(ValueError):
    """A plan request that cannot be planned (the message names field or rule)."""


def standing_hip_y(base) -> float:
    """Return the hip y a walk (a Segment) ends standing at (0 for a planar walk)."""
    channels = base.plan.channels
    return float(base.final_row[0][channels.index('hip_y')]) if 'hip_y' in channels else 0.0


def sideways(start_y, goal_y) -> bool:
    """Return whether a 3D walk from ``start_y`` (None: 0) must side-step to ``goal_y``."""
    return goal_y is not None and abs(goal_y - (start_y or 0.0)) > 1e-9


def planner_arguments(start_y, goal_y, takeover=False, yaw=0.0) -> dict:
    """Return the planner's y and yaw arguments: none for a walk along x (requests as before)."""
    return ({} if takeover or abs(start_y or 0.0) <= 1e-9 else {'start_y_m': start_y}) | (
        {'goal_y_m': goal_y} if sideways(start_y, goal_y) else {}) | (
        {'goal_yaw_rad': float(yaw)} if yaw else {})


def check_facing(plan, boundary, running) -> None:
    """
    Refuse a walk from a turned robot: walks start facing +x (RequestError, naming it).

    ``boundary``: the running walk's takeover state (None: from its standing pose).
    """
    if boundary is not None:
        yaw = max(abs(f.yaw_rad or 0.0) for f in (boundary.rear, boundary.front))
        where = f'its feet are turned at the takeover t = {boundary.time_s:.3f} s'
    else:
        channels = plan.channels
        yaw = abs(float(plan.at_time(plan.duration_s).position[0, channels.index('hip_yaw')])) \
            if 'hip_yaw' in channels else 0.0
        where = 'it ' + ('will stand' if running else 'stands')
    if yaw > 1e-9:
        raise RequestError(f'{where} turned by {yaw:.4g} rad from +x: a walk starts facing +x '
                           '(walks from a turned pose are not planned yet); the robot stays '
                           'where it is')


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
