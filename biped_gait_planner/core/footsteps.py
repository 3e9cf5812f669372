"""
Step lengths that leave the walk room: the planner's choice of steps to a goal.

A step of length ``s`` leaves the double support between the rear toe and the front heel
``|s - (heel + toe)|`` long (the feet overlap when ``s`` is shorter): a step within
:func:`pinch_room_m` of heel + toe pinches the support to a few millimetres, too thin to carry
the ZMP with its margin. :func:`step_sequences` returns the sequences of step lengths to a goal
that keep clear of it, the equal steps of the preferred counts first, then those with one
step set apart.

A swing (the foot's travel) must be long enough for the foot angles: the ankle rolled over
the toe by ``foot.toe_off_angle_rad`` must lie behind the swing's apex, and the ankle rolled
back over the heel by ``foot.heel_strike_angle_rad`` ahead of it.
:attr:`StepRules.shortest_swing_m` is the shortest; a shorter swing rolls its foot by less
(:func:`~.step.foot_angles`).
"""

from dataclasses import dataclass
import math
from typing import List, Sequence, Tuple

from .params import GaitParams

#: Steps this close to heel + toe long (m) leave the double support too thin: the sagittal
#: robot's room, and the least of a 3D robot's (:func:`pinch_room_m`).
PINCH_ROOM_M = 0.05
#: A walk over boxes, with side steps or turning tries other ways while its margin is below
#: this, and keeps the best.
ROOM_MARGIN_M = 0.015
#: A 3D walk's pinch room leaves the ZMP this much more than ROOM_MARGIN_M mid-way (m): the
#: fitted ZMP passes the middle of a double support within about a millimetre.
PINCH_HEADROOM_M = 0.002
#: A swing is at least this many times the shortest the foot angles allow.
SWING_SLACK = 1.1


def leaves_room(step_m: float, pinch_m: float, room_m: float = PINCH_ROOM_M) -> bool:
    """Return whether a step of ``step_m`` is ``room_m`` or more from ``pinch_m``."""
    return abs(step_m - pinch_m) >= room_m - 1e-9


def pinch_room_m(params: GaitParams) -> float:
    """
    Return how far from heel + toe long a step of ``params``' robot keeps.

    The sagittal robot: PINCH_ROOM_M (its support is the line from the rear toe to the front
    heel, ``g`` long, and the ZMP passes its middle ``g / 2`` inside). A 3D robot's feet stand
    ``leg.hip_width_m`` apart: the double support of a rear foot on its toe and a front foot
    on its heel is the hull of two edges ``foot.width_m`` wide, ``g`` apart along x. Its
    middle, where the ZMP passes the centre line, lies ``(w / 2) g / sqrt(g^2 + hip_width^2)``
    inside the slanted sides. The room is the ``g`` that leaves ROOM_MARGIN_M +
    PINCH_HEADROOM_M there, and at least PINCH_ROOM_M.
    """
    if not params.walk.lateral:
        return PINCH_ROOM_M
    margin, half_width = ROOM_MARGIN_M + PINCH_HEADROOM_M, 0.5 * params.foot.width_m
    if margin >= half_width:   # no gap leaves it: the steps keep as far as they can
        return math.inf
    room = params.leg.hip_width_m * margin / math.sqrt(half_width ** 2 - margin ** 2)
    return max(PINCH_ROOM_M, room)


@dataclass(frozen=True)
class StepRules:
    """
    The limits a walk's steps keep (from :class:`~.params.GaitParams`).

    Attributes
    ----------
    max_step_m : float
        ``step.max_length_m``.
    pinch_m : float
        ``foot.heel_length_m + foot.toe_length_m``: the step at which the rear toe meets the
        front heel.
    shortest_swing_m : float
        The shortest swing the foot angles and the apex allow, times SWING_SLACK.
    max_back_m : float
        ``step.max_back_m``: the longest step back (its foot does not roll: no pinch).
    pinch_room_m : float
        How far a step keeps from ``pinch_m`` (:func:`pinch_room_m`).

    """

    max_step_m: float
    pinch_m: float
    shortest_swing_m: float
    max_back_m: float = 0.0
    pinch_room_m: float = PINCH_ROOM_M

    @classmethod
    def of(cls, params: GaitParams) -> 'StepRules':
        """Return the rules of ``params`` (a GaitParams) on level ground."""
        f = params.foot
        toe_off = f.toe_length_m * (1.0 - math.cos(f.toe_off_angle_rad)) + \
            f.ankle_height_m * math.sin(f.toe_off_angle_rad)
        strike = f.heel_length_m * (1.0 - math.cos(f.heel_strike_angle_rad)) + \
            f.ankle_height_m * math.sin(f.heel_strike_angle_rad)
        # The apex lies this share of the swing ahead of its start (swings._apex).
        share = min(max(params.swing.apex_x_m / (2.0 * params.step.length_m), 1e-3), 1 - 1e-3)
        return cls(max_step_m=params.step.max_length_m,
                   pinch_m=f.heel_length_m + f.toe_length_m,
                   shortest_swing_m=SWING_SLACK * max(toe_off / share, strike / (1.0 - share)),
                   max_back_m=params.step.max_back_m, pinch_room_m=pinch_room_m(params))

    def allows(self, steps_m: Sequence[float]) -> bool:
        """Return whether each step of ``steps_m`` keeps its limit (ahead: clear of the pinch)."""
        return all(0.0 <= s <= self.max_step_m + 1e-12
                   and leaves_room(s, self.pinch_m, self.pinch_room_m)
                   or -self.max_back_m - 1e-12 <= s < 0.0 for s in steps_m)


def step_sequences(distance_m: float, rules: StepRules,
                   counts: Sequence[int]) -> List[Tuple[float, ...]]:
    """
    Return the step lengths to walk ``distance_m`` that keep ``rules``, best first.

    For each count of ``counts`` in turn: its equal steps, then the sequences of equal steps
    but one (the last or the first) set to the nearest length clear of the pinch (just
    shorter or just longer). Empty when no sequence keeps the rules (the caller then plans
    the equal steps of ``counts[0]`` and reports what fails).
    """
    out: List[Tuple[float, ...]] = []
    special = (rules.pinch_m - rules.pinch_room_m, rules.pinch_m + rules.pinch_room_m) \
        if distance_m > 0.0 else ()   # (steps back are equal)
    for n in counts:
        if n <= 0:
            candidates: List[Tuple[float, ...]] = [()]
        else:
            candidates = [(distance_m / n,) * n]
            for v in special if n >= 2 else ():
                rest = (distance_m - v) / (n - 1)
                candidates += [(rest,) * (n - 1) + (v,), (v,) + (rest,) * (n - 1)]
        out += [c for c in candidates if c not in out and rules.allows(c)
                and all(s * distance_m >= 0.0 for s in c)]   # all ahead, or all back
    return out


def side_landings(start_y_m: Tuple[float, float], goal_y_m: float, swing_feet: Sequence[int],
                  width_m: float, max_side_m: float) -> List[float] | None:
    """
    Return the landing y of each swing (the foot's centre line) of a walk to ``goal_y_m``.

    The walk ends with the feet ``width_m`` apart about ``goal_y_m`` (left at + width / 2).
    The leading foot (on the side the walk goes) moves by equal shares in its swings that
    a swing of the other foot follows; the trailing foot closes up to ``width_m`` from it
    (or to its own end, if nearer), so the feet never stand closer than ``width_m`` (or
    than at the start, if closer). ``start_y_m`` is (left, right), ``swing_feet`` each swing's
    foot (0 left, 1 right). None when a swing would move its foot more than ``max_side_m``
    or the last swings cannot bring both feet to their ends: more swings are needed.
    """
    y = [float(start_y_m[0]), float(start_y_m[1])]
    target = (goal_y_m + 0.5 * width_m, goal_y_m - 0.5 * width_m)
    lead = 0 if goal_y_m >= 0.5 * (y[0] + y[1]) else 1
    trail = 1 - lead
    last_trail = max((s for s, f in enumerate(swing_feet) if f == trail), default=-1)
    useful = [s for s, f in enumerate(swing_feet) if f == lead and s < last_trail]
    narrowest = min(width_m, y[0] - y[1]) - 1e-9
    out: List[float] = []
    for s, foot in enumerate(swing_feet):
        before = y[foot]
        if foot == lead and s in useful:
            y[foot] += (target[foot] - y[foot]) / (len(useful) - useful.index(s))
        elif foot == lead:
            y[foot] = target[foot]
        else:   # close up to width_m from the leading foot, or to the end if nearer
            sign = 1.0 if lead == 0 else -1.0
            bound = y[lead] - sign * width_m
            y[foot] = target[foot] if sign * (bound - target[foot]) >= -1e-12 else bound
        if abs(y[foot] - before) > max_side_m + 1e-9 or y[0] - y[1] < narrowest:
            return None
        out.append(y[foot])
    return out if all(abs(y[f] - target[f]) <= 1e-9 for f in range(2)) else None


def step_to(distance_m: float, rules: StepRules, count: int, length_m: float,
            max_length_m: float) -> List[Tuple[float, ...]]:
    """
    Return at least ``count`` steps to walk ``distance_m`` stepping to the front foot.

    A step ahead and then one beside it (0), in turn, then steps of 0: the double support
    of a side step is then the feet side by side or a step apart, never the thin one of a
    short step. The fewest steps ahead of at most ``length_m`` that keep ``rules``, else
    the most of at most ``max_length_m``; empty when none keeps them.
    """
    fewest = max(math.ceil(distance_m / length_m - 1e-9), 1)
    longest = max(math.ceil(distance_m / max_length_m - 1e-9), 1)
    for ahead in list(range(fewest, max(count // 2, fewest) + 1)) + list(
            range(fewest - 1, longest - 1, -1)):
        steps = (distance_m / ahead, 0.0) * ahead + (0.0,) * max(count - 2 * ahead, 0)
        if rules.allows(steps):
            return [steps]
    return []
