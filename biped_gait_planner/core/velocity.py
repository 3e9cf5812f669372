"""
The velocity walk: one command (vx, vy, wz) a step, walked from rest or from a running walk.

:func:`plan_velocity_walk` lays one stride per command (:mod:`.strides`), then one that brings
the feet side by side, and assembles the walk as every walk is (:func:`~.assembly.assemble`):
the same swings, hip fit, ZMP margin and checks. Its feet touch flat (their footholds have
headings, :func:`~.step.in_plane`). :func:`commands_at_steps` turns a schedule of commands
("from time T on, this twist") into the command of each step: the one in force when the
step's swing starts. The node plans a few steps of the latest command this way at each step
boundary; the CLI plans a whole schedule.
"""

import math
from typing import Any, Dict, List, Sequence, Tuple

from .assembly import assemble
from .boundary import BoundaryState
from .errors import ParameterError
from .frame import to_local
from .lateral import LEAD_IN_S
from .params import GaitParams, MAX_STEPS
from .phases import StepTimes
from .step import Foothold
from .strides import Command, plan_strides, StrideLimits
from .terrain import Ground
from .turns import around
from .walk import FEET, WalkPlan

#: A schedule entry: from time t (s) on, the command (vx m/s, vy m/s, wz rad/s).
Timed = Tuple[float, float, float, float]


def commands_at_steps(schedule: Sequence[Timed], params: GaitParams) -> List[Command]:
    """
    Return each step's command of a walk from rest that follows ``schedule``.

    Swing k starts at ``LEAD_IN_S + k timing.step_period_s`` and takes the command in force
    then. The walk ends at the first step whose command is zero (that step brings the feet
    together), so the schedule must end with a zero command.

    Raises
    ------
    ParameterError
        Naming ``cmd_vel`` when the times do not increase from 0, a value is not finite, the
        last command is not zero, or the walk would need more than MAX_STEPS steps.

    """
    if not schedule:
        raise ParameterError('cmd_vel', [], 'needs at least one command (T VX VY WZ)')
    times = [float(e[0]) for e in schedule]
    for entry in schedule:
        if len(entry) != 4 or not all(math.isfinite(float(v)) for v in entry):
            raise ParameterError('cmd_vel', list(entry), 'each command is 4 finite numbers: '
                                 'T (s) VX (m/s) VY (m/s) WZ (rad/s)')
    if times[0] != 0.0 or any(b <= a for a, b in zip(times, times[1:])):
        raise ParameterError('cmd_vel', times, 'the times must start at 0 and increase')
    if any(float(v) for v in schedule[-1][1:]):
        raise ParameterError('cmd_vel', list(schedule[-1]), 'the last command must be zero '
                             '(0 0 0): a velocity walk ends standing at rest')
    period = StepTimes.of(params.timing).period_s
    out: List[Command] = []
    k = 0
    while True:
        t = LEAD_IN_S + k * period
        now = [e for e in schedule if e[0] <= t + 1e-9][-1]
        command = (float(now[1]), float(now[2]), float(now[3]))
        if not any(command):
            return out
        out.append(command)
        k += 1
        if k > MAX_STEPS:
            raise ParameterError('cmd_vel', times[-1], f'needs more than {MAX_STEPS} steps')


def plan_velocity_walk(params: GaitParams, commands: Sequence[Command],
                       start: BoundaryState | None = None, *, start_x_m: float = 0.0,
                       start_y_m: float = 0.0, start_yaw_rad: float = 0.0) -> WalkPlan:
    """
    Plan a walk of one stride per command of ``commands``, ending standing at rest.

    Parameters
    ----------
    params : GaitParams
        Validated parameters (``walk.lateral``, level ground).
    commands : sequence of (vx, vy, wz)
        Each step's command in the robot's frame (m/s, m/s, rad/s), limited to the step
        limits (:class:`~.strides.StrideLimits`; ``WalkPlan.limited`` names those that cut).
    start : BoundaryState, optional
        Take over a running walk at this step boundary (its frame stays the walk's).
    start_x_m, start_y_m, start_yaw_rad : float
        The standing pelvis pose in the world, from rest (ignored with ``start``).

    Raises
    ------
    ParameterError
        Naming ``walk.lateral``, ``terrain.type`` or ``commands`` when the walk cannot be a
        velocity walk.
    PlanningError
        When the walk fails its checks (names the step).

    """
    if not params.walk.lateral:
        raise ParameterError('walk.lateral', False, 'must be true for a velocity walk (the '
                             'planar robot walks along x to goals only)')
    if params.terrain.type != 'level':
        raise ParameterError('terrain.type', params.terrain.type, 'must be level for a '
                             'velocity walk (it may turn; terrain is a profile along x)')
    values = [float(v) for c in commands for v in c]
    if len(commands) > MAX_STEPS or not all(math.isfinite(v) for v in values) \
            or any(len(c) != 3 for c in commands):
        raise ParameterError('commands', list(commands)[:3], f'must be at most {MAX_STEPS} '
                             'commands of 3 finite numbers (vx, vy, wz)')
    for name, value in (('start_x_m', start_x_m), ('start_y_m', start_y_m),
                        ('start_yaw_rad', start_yaw_rad)):
        if not math.isfinite(value):
            raise ParameterError(name, value, 'must be a finite number')
    limits = StrideLimits.of(params)
    width = params.leg.hip_width_m
    if start is None:
        heading = float(start_yaw_rad)
        x, y = to_local(heading, float(start_x_m), float(start_y_m))
        first = _first_foot(commands)
        rear, stance = (around((x, y), 0.0, foot, width) for foot in (first, 1 - first))
        hip_start: Tuple[Tuple[float, ...], Tuple[float, ...]] = (
            (x, 0.0, 0.0), (params.hip.min_height_m, 0.0, 0.0))
        origin = x
    else:
        heading = start.heading_rad
        first = FEET.index(start.rear_foot)
        rear_y, front_y = start.feet_y(width)
        rear = (start.rear.x_m, rear_y, start.rear.yaw_rad or 0.0)
        stance = (start.front.x_m, front_y, start.front.yaw_rad or 0.0)
        hip_start = (start.hip_x, start.hip_z)
        origin = start.origin_x_m
    strides = plan_strides(stance, first, commands, limits)
    footholds = [Foothold(p[0], 0.0, 0.0, y_m=p[1], yaw_rad=p[2])
                 for p in (rear, stance) + strides.landings]
    request: Dict[str, Any] = {
        'params': params.to_mapping(), 'strides': [list(map(float, c)) for c in commands],
        'start': None if start is None else start.to_mapping()}
    request |= {k: float(v) for k, v in (('start_x_m', start_x_m), ('start_y_m', start_y_m),
                                         ('start_yaw_rad', start_yaw_rad))
                if start is None and v}
    ground = Ground(params.terrain, origin, params.step.length_m)
    plan = assemble(params, request, start, hip_start, ground, footholds, strides.swing_feet,
                    footholds[2:], len(strides.swing_feet) - 1, params.step.length_m)
    plan.heading_rad = heading
    plan.limited = strides.limited
    return plan


def _first_foot(commands: Sequence[Command]) -> int:
    """
    Return the first swing's foot from rest (0 left, 1 right).

    The foot on the side the first moving command goes (sideways, else turning) leads, so
    that a walk to the right is the mirror of one to the left; the right foot otherwise.
    """
    for _, vy, wz in commands:
        if vy or wz:
            return 0 if (vy or wz) > 0.0 else 1
    return 1
