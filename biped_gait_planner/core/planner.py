"""
Walks of N steps (SPEC 6-7): the planner that assembles, checks and returns a WalkPlan.

A walk of N steps advances the hip by N step lengths D. It has N + 1 swings: the first (right
foot) and the last bring a foot from beside the other to one step ahead (half steps, D), the
others are full steps (2 D). Swing s starts at s T_c; the walk lasts N T_c + T_c + T_d. The hip
is at rest at both ends, follows the periodic hip from the end of the first swing's single
support to the start of the last swing, and joins these with C2 (method 3) or C1 pieces.

Here: :func:`plan_walk` and :func:`plan_from_request`; the assembly (step count, footholds,
swings of :mod:`.swings`, feet tracks, hip, the ZMP hip of :mod:`.zmp_hip`, the short-walk
retry); the reach check; the feasibility check (:class:`Feasibility`); and the hip offsets
that maximise the stability margin (:func:`optimize_offsets`, Eq. 5).
"""

from dataclasses import dataclass, replace
import math

import numpy as np
from scipy.optimize import minimize

from .assembly import assemble
from .errors import ParameterError, PlanningError
from .footsteps import ROOM_MARGIN_M, side_landings, step_sequences, step_to, StepRules
from .frame import to_local
from .params import GaitParams, MAX_STEPS
from .step import Foothold
from .terrain import box_step_choices, Ground
from .turns import turn_footholds
from .velocity import plan_velocity_walk
from .walk import BoundaryState, FEET, WalkPlan

#: What a request of the first release (no hip.mode) was planned with.
FIRST_RELEASE_PARAMS = {'hip.mode': 'offsets', 'walk.allow_infeasible': True}
# A walk to a goal of at most this many steps whose plan is infeasible is planned again with
# one step fewer (longer, within step.max_length_m), then up to EXTRA_STEPS more (shorter):
# other steps move every contact change (:func:`_step_choices`; one of 130 random requests
# missed the margin by 0.1 mm with its first steps). Longer walks are refused at once.
RETRY_MAX_STEPS = 40
EXTRA_STEPS = 2
#: At most this many step sequences are planned before a walk to a goal is refused.
MAX_TRIES = 4
#: A walk over boxes tries other ways while its margin is below this (ROOM_MARGIN_M and 3 mm
#: more), and keeps the best: the first way that keeps just 15 mm is often the one with the
#: longest step across the box (0.34 m after one of 0.10 m, where two short steps leave a
#: 0.28 m crossing and 19.4 mm).
BOX_ROOM_MARGIN_M = ROOM_MARGIN_M + 0.003


def _steps_for(distance_m, step_length_m):
    n = int(math.ceil(distance_m / step_length_m - 1e-9))
    return max(n, 0)


def plan_walk(params: GaitParams, start_x_m: float = 0.0, goal_x_m: float | None = None,
              start: BoundaryState | None = None, *, start_y_m: float = 0.0,
              goal_y_m: float | None = None, goal_yaw_rad: float = 0.0,
              start_yaw_rad: float = 0.0, strides=None) -> WalkPlan:
    """
    Plan a walk that ends standing at rest with the hip at ``goal_x_m`` (and ``goal_y_m``).

    Parameters
    ----------
    params : GaitParams
        Validated parameters.
    start_x_m : float
        Where the robot stands (hip and both feet) before the walk; ignored with ``start``.
    goal_x_m : float, optional
        Final hip x. ``None``: ``walk.num_steps`` steps of ``step.length_m``. Otherwise the
        steps of :func:`_step_choices` are planned in turn until one walk is feasible; the
        first error is raised if none is.
    start : BoundaryState, optional
        Take over a running walk at this step boundary (its time is the new walk's t = 0).
    start_y_m, goal_y_m : float
        A 3D walk's start y (hip and the feet's middle; ignored with ``start``) and final hip
        y (None: the start's). The walk side-steps there, at most ``step.max_side_m`` a
        step (:func:`~.footsteps.side_landings`), facing +x.
    goal_yaw_rad : float
        A 3D walk's final heading on level ground (rad, about +z): at the goal it turns in
        place (:mod:`.turns`), at most ``step.max_turn_rad`` a step.
    start_yaw_rad : float
        A 3D walk's start heading on level ground (ignored with ``start``, whose
        ``heading_rad`` it is): the walk is planned facing +x in the frame turned by it
        (:mod:`.frame`) and shown turned back. With it, ``goal_x_m`` needs ``goal_y_m``.
        All positions and headings given are the world's.
    strides : sequence of (vx, vy, wz), optional
        A velocity walk instead of a goal: one stride per command, then the feet side by
        side (:func:`~.velocity.plan_velocity_walk`; no goal argument may be given).

    Raises
    ------
    ParameterError
        When the legs cannot reach a planned pose or the request breaks a rule.
    PlanningError
        When the terrain or the foot geometry makes a step impossible (names the step).

    """
    if strides is not None:
        goals = {'goal_x_m': goal_x_m, 'goal_y_m': goal_y_m, 'goal_yaw_rad': goal_yaw_rad}
        for name, value in goals.items():
            if value:
                raise ParameterError(name, value, 'must not be given with strides (a velocity '
                                     'walk has no goal)')
        return plan_velocity_walk(params, strides, start, start_x_m=start_x_m,
                                  start_y_m=start_y_m, start_yaw_rad=start_yaw_rad)
    given = {'start_x_m': start_x_m, 'goal_x_m': goal_x_m, 'start_y_m': start_y_m,
             'goal_y_m': goal_y_m, 'goal_yaw_rad': goal_yaw_rad, 'start_yaw_rad': start_yaw_rad}
    for name, value in given.items():
        if value is not None and not math.isfinite(value):
            raise ParameterError(name, value, 'must be a finite number')
    for name in ('start_y_m', 'goal_y_m', 'goal_yaw_rad', 'start_yaw_rad'):
        if given[name] and not params.walk.lateral:
            raise ParameterError(name, given[name], 'must be 0 (walk.lateral is false: the '
                                 'planar robot walks along x only)')
        if given[name] and 'yaw' in name and params.terrain.type != 'level':
            raise ParameterError(name, given[name], 'must be 0: the robot turns on level '
                                 f'ground only (terrain.type {params.terrain.type})')
    heading = float(start_yaw_rad) if start is None else start.heading_rad
    if heading and goal_x_m is not None and goal_y_m is None:
        raise ParameterError('goal_y_m', goal_y_m, 'must be given with goal_x_m for a walk '
                             f'that starts turned (start heading {heading:g} rad)')
    request = {'params': params.to_mapping(), 'start_x_m': float(start_x_m),
               'goal_x_m': None if goal_x_m is None else float(goal_x_m),
               'start': None if start is None else start.to_mapping()}
    request |= {k: float(v) for k, v in (('start_y_m', start_y_m), ('goal_y_m', goal_y_m),
                                         ('goal_yaw_rad', goal_yaw_rad),
                                         ('start_yaw_rad', start_yaw_rad if start is None else 0))
                if v is not None and (v or k == 'goal_y_m')}
    if heading:   # planned in the walk's frame (.frame), where it starts facing +x
        start_x_m, start_y_m = to_local(heading, start_x_m, start_y_m)
        if goal_x_m is not None:   # (with its y: checked above)
            goal_x_m, goal_y_m = to_local(heading, goal_x_m, float(goal_y_m or 0.0))
        goal_yaw_rad = math.remainder(goal_yaw_rad - heading, 2.0 * math.pi)
    side = (float(start_y_m), None if goal_y_m is None else float(goal_y_m),
            float(goal_yaw_rad))
    chosen = params
    initial_margin = None
    if params.hip.optimize_offsets or params.hip.mode == 'optimized':
        result = optimize_offsets(params, start_x_m=start_x_m, goal_x_m=goal_x_m, start=start)
        chosen = params.with_overrides({'hip.liftoff_offset_m': result.liftoff_offset_m,
                                        'hip.touchdown_offset_m': result.touchdown_offset_m})
        initial_margin = result.initial_margin_m
    first_error, best, target = None, None, -math.inf
    fewest = _side_steps(params, start, side)
    choices = _step_choices(params, goal_x_m, start_x_m, start, fewest, bool(goal_yaw_rad))
    if fewest or goal_yaw_rad:
        target = ROOM_MARGIN_M
    if params.terrain.type == 'obstacles' and params.terrain.obstacles_m:
        front_x, origin = ((start_x_m, start_x_m) if start is None else
                           (start.front.x_m, start.origin_x_m))
        choices = box_step_choices(params, front_x, origin, choices[0], goal_x_m is not None)
        target = BOX_ROOM_MARGIN_M
    for steps in choices[:2 * MAX_TRIES]:
        try:
            plan = _build_roomy(chosen, request, start_x_m, side, start, initial_margin, steps,
                                target)
        except PlanningError as exc:
            first_error = first_error or exc
        except ParameterError:   # other steps than the preferred ones the legs cannot reach
            if first_error is None:
                raise
        else:
            if (plan.min_margin_m or 0.0) >= target:
                best = plan
                break
            best = max(([best] if best else []) + [plan], key=lambda p: p.min_margin_m or 0.0)
    if best is not None:
        best.heading_rad = heading   # shown in the world (.frame)
        return best
    raise first_error  # type: ignore[misc]  # set: choices is never empty


def _step_choices(params, goal_x_m, start_x_m, start, fewest: int,
                  turning: bool = False) -> list:
    """
    Return the step lengths to try, best first (:mod:`.footsteps`).

    No goal: ``walk.num_steps`` of ``step.length_m``. A goal: the smallest count of steps
    <= ``step.length_m``, for RETRY_MAX_STEPS steps at most also one fewer and EXTRA_STEPS
    more; the sequences clear of the pinch, MAX_TRIES at most, else the smallest count's.
    A 3D walk that side-steps takes at least the ``fewest`` steps its side steps need; its second
    choice steps to the front foot and beside it in turn (:func:`~.footsteps.step_to`). A
    walk that ends ``turning`` may take no step ahead at all.
    """
    if goal_x_m is None:
        return [(params.step.length_m,) * params.walk.num_steps]
    rest_x = start_x_m if start is None else None
    count = _step_count(params, goal_x_m, rest_x, start, sideways=fewest > 0 or turning)
    counts = [count]
    if 0 < count <= RETRY_MAX_STEPS:
        longest = _step_count(params, goal_x_m, rest_x, start, params.step.max_length_m)
        counts += [count - 1] * (count - 1 >= max(longest, 1)) + [
            count + extra for extra in range(1, EXTRA_STEPS + 1)]
    if fewest > count:   # the side steps need more steps than the way ahead
        counts = [fewest + extra for extra in range(EXTRA_STEPS + 1)]
    counts = [c for c in counts if c >= fewest]
    front_x = start_x_m if start is None else start.front.x_m
    distance = goal_x_m - front_x
    rules = StepRules.of(params)
    choices = step_sequences(distance, rules, counts)[:MAX_TRIES]
    if fewest:
        choices[1:1] = step_to(distance, rules, fewest, params.step.length_m,
                               params.step.max_length_m)
    n = max(count, fewest)
    return choices or [(distance / n,) * n if n else ()]


def _step_count(params, goal_x_m, rest_x_m, start, length_m: float | None = None,
                sideways: bool = False) -> int:
    """
    Return the smallest step count to ``goal_x_m`` with steps <= ``step.length_m``.

    A goal behind is walked to backwards, in steps <= ``step.max_back_m``: by the 3D robot
    on level ground only (the planar robot has no lead-in to shift its weight first).
    """
    length = params.step.length_m if length_m is None else length_m
    front_x = rest_x_m if start is None else start.front.x_m
    distance = goal_x_m - front_x
    if distance < -1e-9:
        why = ('the planar robot (walk.lateral false) walks forward only'
               if not params.walk.lateral else
               f'walking backwards is on level ground only (terrain.type {params.terrain.type})'
               if params.terrain.type != 'level' else None)
        if why is not None:
            raise ParameterError('goal_x_m', goal_x_m, f'must lie ahead of the start x '
                                 f'({front_x:g}): {why}')
        length = params.step.max_back_m
    n = _steps_for(abs(distance), length)
    if n > MAX_STEPS:
        raise ParameterError('walk.num_steps', n, f'the walk of {distance:.3f} m would need '
                             f'{n} steps of at most {length:g} m; at most {MAX_STEPS}')
    if start is None and n == 0 and not sideways:
        raise ParameterError('goal_x_m', goal_x_m, f'must lie ahead of the start x '
                             f'({front_x:g}) for a walk from rest')
    return n


def _side_steps(params, start, side) -> int:
    """Return the fewest steps (swings - 1) a 3D walk's side steps need (0: none)."""
    if not params.walk.lateral:
        return 0
    feet_y, goal_y = _start_feet_y(params, start, side)
    first = _first_foot(params, start, side)
    for n in range(MAX_STEPS + 1):
        swing_feet = [first if s % 2 == 0 else 1 - first for s in range(n + 1)]
        if side_landings(feet_y, goal_y, swing_feet, params.leg.hip_width_m,
                         params.step.max_side_m) is not None:
            return n
    raise ParameterError('step.max_side_m', params.step.max_side_m,
                         f'the walk to y = {goal_y:g} m would need more than {MAX_STEPS} steps')


def _first_foot(params, start, side) -> int:
    """
    Return the first swing's foot (0 left, 1 right): the rear foot at a takeover.

    From rest the right foot, or the left one when the walk goes to the right (-y): the
    foot away from the way it goes swings first, so that a walk to the right is the mirror
    of one to the left.
    """
    if start is not None:
        return FEET.index(start.rear_foot)
    if params.walk.lateral:
        feet_y, goal_y = _start_feet_y(params, start, side)
        return 0 if goal_y < 0.5 * (feet_y[0] + feet_y[1]) - 1e-12 else 1
    return 1


def _start_feet_y(params, start, side) -> tuple:
    """Return the feet's y (left, right) before a 3D walk, and the hip y it ends at."""
    half = 0.5 * params.leg.hip_width_m
    if start is None:
        feet = (side[0] + half, side[0] - half)
    else:
        rear, front = start.feet_y(params.leg.hip_width_m)
        feet = (rear, front) if start.rear_foot == FEET[0] else (front, rear)
    return feet, (0.5 * (feet[0] + feet[1]) if side[1] is None else side[1])


def _side_footholds(params, start, side, footholds, swing_feet) -> tuple:
    """
    Return a 3D walk's footholds with their y, and each swing's landing y.

    (:func:`~.footsteps.side_landings`; the last swing lands beside the last foothold.)
    """
    feet_y, goal_y = _start_feet_y(params, start, side)
    landings = side_landings(feet_y, goal_y, swing_feet, params.leg.hip_width_m,
                             params.step.max_side_m)
    if landings is None:
        raise PlanningError(f'{len(swing_feet) - 1} steps cannot side-step '
                            f'{goal_y - 0.5 * sum(feet_y):.3f} m at most step.max_side_m = '
                            f'{params.step.max_side_m:g} m a step',
                            name='step.max_side_m')
    first = swing_feet[0]
    y = [feet_y[first], feet_y[1 - first]] + landings
    return [replace(f, y_m=float(v)) for f, v in zip(footholds, y)], landings


def _build_roomy(params, request, start_x_m, side, start, initial_margin_m, steps_m,
                 target_m: float) -> WalkPlan:
    """
    Return :func:`_build`'s walk; a sagittal walk over boxes from rest also leads in.

    Planned as the paper's walk (no lead-in) first: where that is refused or keeps less than
    ``target_m`` (a box near the start: the first single support needs the hip moved before
    the first swing), the walk that stands :data:`~.lateral.LEAD_IN_S` first is planned too,
    and the one with the larger margin kept (the first error raised if both are refused).
    """
    arguments = (params, request, start_x_m, side, start, initial_margin_m, steps_m)
    if start is not None or params.walk.lateral or params.terrain.type != 'obstacles':
        return _build(*arguments)
    try:
        plan = _build(*arguments)
    except PlanningError as exc:
        try:
            return _build(*arguments, leads_in=True)
        except PlanningError:
            raise exc from None
    if (plan.min_margin_m or 0.0) >= target_m:
        return plan
    try:
        led = _build(*arguments, leads_in=True)
    except PlanningError:
        return plan
    return max((plan, led), key=lambda p: p.min_margin_m or 0.0)


def _build(params, request, start_x_m, side, start, initial_margin_m,
           steps_m, leads_in: bool | None = None) -> WalkPlan:
    """Assemble and check the walk of ``steps_m`` (lengths, m); ``leads_in``: assemble's."""
    length = params.step.length_m
    if start is None:
        origin = float(start_x_m)
        front_x = origin
        ground = Ground(params.terrain, origin, length)
        h0, q0 = (ground.foothold(0, origin) if params.terrain.type != 'rough' else (0.0, 0.0))
        rear = front = Foothold(origin, h0, q0)
        first_index = 0
        hip_start = ((origin, 0.0, 0.0), (params.hip.min_height_m + h0, 0.0, 0.0))
    else:
        origin = start.origin_x_m
        rear, front = start.rear, start.front
        front_x = front.x_m
        ground = Ground(params.terrain, origin, length)
        first_index = start.front_index
        hip_start = (start.hip_x, start.hip_z)
    n = len(steps_m)
    step = length if n == 0 else sum(steps_m) / n
    footholds = [rear, front]
    landings = (front_x + np.cumsum(steps_m)).tolist()
    ground.require_footholds(first_index + n, first_index)
    for j, x in enumerate(landings, 1):
        h, q = ground.foothold(first_index + j, x)
        footholds.append(Foothold(x, h, q))
    num_swings = n + 1
    first = _first_foot(params, start, side)
    swing_feet = [first if s % 2 == 0 else 1 - first for s in range(num_swings)]
    landings = footholds[2:]
    if params.walk.lateral:
        footholds, landings_y = _side_footholds(params, start, side, footholds, swing_feet)
        footholds, swing_feet = turn_footholds(params, footholds, swing_feet, landings_y,
                                               side[2])
        num_swings = len(swing_feet)
        landings = footholds[2:] if len(footholds) == num_swings + 2 else (
            footholds[2:] + [replace(footholds[-1], y_m=landings_y[-1])])
    return assemble(params, request, start, hip_start, ground, footholds, swing_feet, landings,
                    n, step, initial_margin_m, leads_in)


def plan_from_request(request: dict) -> WalkPlan:
    """
    Re-plan the walk described by ``WalkPlan.request`` (as stored in bags).

    A request of the first release (its parameters have no ``hip.mode``) is planned as that
    release did: with the paper's offsets hip and without the feasibility check; one of the
    first two (no ``timing.contact_overlap_s``) with the paper's contact schedule, and its
    ``zmp.tolerance_m`` as ``zmp.min_margin_m`` = -tolerance.

    Parameters
    ----------
    request : dict
        ``params`` (a flat mapping of the parameters), ``start_x_m``, ``goal_x_m`` and
        ``start`` (a :meth:`BoundaryState.to_mapping`, or None); a side walk's
        ``start_y_m`` and ``goal_y_m``; a turning walk's ``goal_yaw_rad``, a turned start's
        ``start_yaw_rad``; a velocity walk's ``strides`` (each step's command,
        :func:`~.velocity.plan_velocity_walk`) instead of a goal.

    Returns
    -------
    WalkPlan
        The same walk as the one that stored the request, sample for sample.

    """
    values = dict(request['params'])
    if 'hip.mode' not in values:
        values.update(FIRST_RELEASE_PARAMS)
    values.setdefault('timing.contact_overlap_s', 0.0)   # the schedule before the third release
    params = GaitParams.from_mapping(values)
    start = request.get('start')
    strides = request.get('strides')
    return plan_walk(params, start_x_m=float(request.get('start_x_m', 0.0)),
                     goal_x_m=request.get('goal_x_m'),
                     start=None if start is None else BoundaryState.from_mapping(start),
                     start_y_m=float(request.get('start_y_m', 0.0)),
                     goal_y_m=request.get('goal_y_m'),
                     goal_yaw_rad=float(request.get('goal_yaw_rad', 0.0)),
                     start_yaw_rad=float(request.get('start_yaw_rad', 0.0)),
                     strides=None if strides is None else [tuple(c) for c in strides])


@dataclass(frozen=True)
class OffsetResult:
    """Hip offsets chosen by :func:`optimize_offsets` and the margins before and after."""

    liftoff_offset_m: float
    touchdown_offset_m: float
    margin_m: float
    initial_margin_m: float


def optimize_offsets(params, start_x_m=0.0, goal_x_m=None, start=None) -> OffsetResult:
    """
    Choose x_sd, x_ed in (0, D_s / 2) that maximise the whole-walk margin (Eq. 5).

    The margin maximised is the smaller of the single- and double-support margins of the
    ``zmp.model`` over the whole walk (start, steps, stop), as Huang et al. 2001 do; the
    margins returned are that figure. A coarse grid over the open square, then Nelder-Mead
    from its best point. An infeasible trial walk counts with its margin (as if
    ``walk.allow_infeasible``); offsets whose walk cannot be planned count as infinitely bad.

    Parameters
    ----------
    params : GaitParams
        Validated parameters; their offsets are the starting point.
    start_x_m, goal_x_m, start
        The walk, as for :func:`plan_walk` (a level walk of the default step count is tried
        with at most 3 steps).

    Returns
    -------
    OffsetResult
        The offsets chosen (the given ones when nothing beats them) and the margins of the
        given and of the chosen offsets.

    """
    # every trial is planned, feasible or not: the margin is what tells them apart
    base = params.with_overrides({'hip.optimize_offsets': False, 'hip.mode': 'offsets',
                                  'walk.allow_infeasible': True, 'walk.lateral': False})
    if base.terrain.type == 'level' and goal_x_m is None and start is None:
        base = base.with_overrides({'walk.num_steps': min(base.walk.num_steps, 3)})
    half = 0.5 * base.step.length_m

    def margin(offsets):
        x_sd, x_ed = offsets
        if not (0.0 < x_sd < half and 0.0 < x_ed < half):
            return -np.inf
        try:
            trial = base.with_overrides({'hip.liftoff_offset_m': float(x_sd),
                                         'hip.touchdown_offset_m': float(x_ed)})
            figures = plan_walk(trial, start_x_m, goal_x_m, start).stability
            return min(figures.margin_m, figures.double_support_margin_m)
        except (ParameterError, PlanningError):
            return -np.inf

    initial = margin((base.hip.liftoff_offset_m, base.hip.touchdown_offset_m))
    grid = np.linspace(0.1, 0.9, 5) * half
    candidates = [(margin((a, b)), a, b) for a in grid for b in grid]
    best = max(candidates)
    result = minimize(lambda v: -margin(v), x0=[best[1], best[2]], method='Nelder-Mead',
                      options={'xatol': 1e-4, 'fatol': 1e-6, 'initial_simplex': [
                          [best[1], best[2]], [best[1] + 0.1 * half, best[2]],
                          [best[1], best[2] + 0.1 * half]]})
    x_sd, x_ed = (result.x if -result.fun >= best[0] else (best[1], best[2]))
    final = max(-result.fun, best[0])
    if not final > initial:
        x_sd, x_ed, final = base.hip.liftoff_offset_m, base.hip.touchdown_offset_m, initial
    return OffsetResult(float(x_sd), float(x_ed), float(final), float(initial))
