"""
Strides: the footholds of a velocity walk, one command (vx, vy, wz) a step.

A stride moves the point beside the stance foot, half ``leg.hip_width_m`` towards the
swinging foot (the pelvis point of feet side by side), by the command times
``timing.step_period_s`` in its own frame: forward, sideways and turned. The swinging foot
lands across that point, so a command held for many steps walks an arc, the feet
``hip_width_m`` apart across it, each foot turned by one stride more than the other.

The limits of a stride (:class:`StrideLimits`):

- forward at most ``step.length_m`` (a flat-footed stride: longer ones that turn leave the
  legs' reach), back at most ``step.max_back_m``;
- sideways: only the foot on the side the command goes moves out, by twice the stride's share
  and at most ``step.max_side_m``; the other foot closes up to ``hip_width_m`` (so feet never
  stand closer than that);
- a turn of at most ``step.max_turn_rad``, and no larger than keeps the landing sole
  ``foot.min_gap_m`` from the stance sole (a foot turned towards the other brings its toe in).

A zero command lands the swinging foot beside the stance foot, turned as it: the feet stand
side by side and the walk stops at rest. Poses are (x, y, yaw) in the walk's frame.
"""

from dataclasses import dataclass
import math
from typing import List, Sequence, Tuple

from .params import GaitParams
from .phases import StepTimes
from .turns import Pose, Sole, sole_gap_m

#: A velocity command in the robot's frame: vx (m/s), vy (m/s), wz (rad/s).
Command = Tuple[float, float, float]
#: Bisection steps of the largest turn that keeps the soles apart (2^-40 of the turn).
_BISECTIONS = 40


@dataclass(frozen=True)
class StrideLimits:
    """
    What one stride may do (from :class:`~.params.GaitParams`).

    Attributes
    ----------
    period_s : float
        ``timing.step_period_s``: a command's stride is the command times this.
    max_forward_m, max_back_m, max_side_m, max_turn_rad : float
        ``step.length_m``, ``step.max_back_m``, ``step.max_side_m``, ``step.max_turn_rad``.
    min_gap_m : float
        ``foot.min_gap_m``.
    hip_width_m : float
        ``leg.hip_width_m``: the feet stand this far apart across the walk.
    sole : tuple
        (heel length, toe length, width) of the sole (m).

    """

    period_s: float
    max_forward_m: float
    max_back_m: float
    max_side_m: float
    max_turn_rad: float
    min_gap_m: float
    hip_width_m: float
    sole: Sole

    @classmethod
    def of(cls, params: GaitParams) -> 'StrideLimits':
        """Return the limits of ``params``."""
        foot, step = params.foot, params.step
        return cls(period_s=StepTimes.of(params.timing).period_s, max_forward_m=step.length_m,
                   max_back_m=step.max_back_m, max_side_m=step.max_side_m,
                   max_turn_rad=step.max_turn_rad, min_gap_m=foot.min_gap_m,
                   hip_width_m=params.leg.hip_width_m,
                   sole=(foot.heel_length_m, foot.toe_length_m, foot.width_m))


@dataclass(frozen=True)
class Strides:
    """
    The landings of a velocity walk.

    Attributes
    ----------
    landings : tuple
        Each swing's landing pose (x, y, yaw); the last swing lands beside the one before.
    swing_feet : tuple
        Each swing's foot (0 left, 1 right), in turn.
    limited : tuple
        The names of the limits that cut a command, each once, in the order first met.

    """

    landings: Tuple[Pose, ...]
    swing_feet: Tuple[int, ...]
    limited: Tuple[str, ...]


def compose(pose: Pose, forward_m: float, side_m: float, turn_rad: float) -> Pose:
    """Return ``pose`` moved by (forward, side) in its own frame and turned by ``turn_rad``."""
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    return (x + c * forward_m - s * side_m, y + s * forward_m + c * side_m, yaw + turn_rad)


def _clamp(value: float, low: float, high: float, name: str, limited: List[str]) -> float:
    if low - 1e-12 <= value <= high + 1e-12:
        return value
    if name not in limited:
        limited.append(name)
    return min(max(value, low), high)


def landing(stance: Pose, swing_foot: int, forward_m: float, side_m: float, turn_rad: float,
            hip_width_m: float) -> Pose:
    """Return where ``swing_foot`` (0 left, 1 right) lands after a stride from ``stance``."""
    toward = 0.5 * hip_width_m if swing_foot == 0 else -0.5 * hip_width_m
    middle = compose(stance, 0.0, toward, 0.0)
    return compose(compose(middle, forward_m, side_m, turn_rad), 0.0, toward, 0.0)


def stride(stance: Pose, swing_foot: int, command: Command, limits: StrideLimits,
           limited: List[str]) -> Pose:
    """
    Return the landing of ``swing_foot`` for ``command`` from ``stance``, within ``limits``.

    The names of the limits that cut the command are added to ``limited``.
    """
    vx, vy, wz = command
    t = limits.period_s
    forward = _clamp(vx * t, -limits.max_back_m, limits.max_forward_m,
                     'step.max_back_m' if vx < 0.0 else 'step.length_m', limited)
    outward = 1.0 if swing_foot == 0 else -1.0
    side = 0.0
    if vy * outward > 0.0:   # this foot leads the way; the other one closes up
        side = _clamp(2.0 * vy * t, -limits.max_side_m, limits.max_side_m, 'step.max_side_m',
                      limited)
    turn = _clamp(wz * t, -limits.max_turn_rad, limits.max_turn_rad, 'step.max_turn_rad',
                  limited)
    width = limits.hip_width_m

    def gap(turn_rad: float) -> float:
        return sole_gap_m(landing(stance, swing_foot, forward, side, turn_rad, width), stance,
                          limits.sole)

    if turn and gap(turn) < limits.min_gap_m:
        lo, hi = 0.0, turn
        for _ in range(_BISECTIONS):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if gap(mid) >= limits.min_gap_m else (lo, mid)
        turn = lo
        if 'foot.min_gap_m' not in limited:
            limited.append('foot.min_gap_m')
    return landing(stance, swing_foot, forward, side, turn, width)


def plan_strides(stance: Pose, swing_foot: int, commands: Sequence[Command],
                 limits: StrideLimits) -> Strides:
    """
    Return the landings of a walk of one stride per command, then one to stop.

    ``stance`` is the pose of the foot that stands as the first swing (of ``swing_foot``)
    starts. After the commands, the next foot lands beside the last one (a zero stride), so
    the walk ends with the feet side by side; a command list that ends in a zero command
    needs no more.
    """
    landings: List[Pose] = []
    feet: List[int] = []
    limited: List[str] = []
    stops = list(commands)
    if not stops or any(stops[-1]):
        stops.append((0.0, 0.0, 0.0))
    for command in stops:
        stance = stride(stance, swing_foot, command, limits, limited)
        landings.append(stance)
        feet.append(swing_foot)
        swing_foot = 1 - swing_foot
    return Strides(tuple(landings), tuple(feet), tuple(limited))
