"""
Ground under the walk: foothold heights and slopes, the ground profile, obstacle boxes (SPEC 7).

All x are measured from where the walk starts (``origin_x_m``).
"""

from dataclasses import dataclass
from typing import cast, List, NoReturn, Sequence, Tuple

import numpy as np
import numpy.typing as npt

from .errors import PlanningError
from .footsteps import leaves_room, PINCH_ROOM_M, pinch_room_m
from .params import GaitParams, Terrain

#: A box's approach: its kind (0 clear and not short, 1 short, 2 in the pinch) and footholds.
Approach = Tuple[int, Tuple[float, ...]]


@dataclass(frozen=True)
class Ground:
    """The terrain of one walk, resolved for its footholds."""

    terrain: Terrain
    origin_x_m: float
    step_length_m: float

    def require_footholds(self, last_index: int, first_index: int = 0) -> None:
        """
        Check that rough ground gives every foothold a walk lands on its height and slope.

        The walk lands on footholds ``first_index + 1`` to ``last_index`` (1-based; 0 is
        where the first walk starts). An empty list means level (0) at every foothold.

        Raises
        ------
        PlanningError
            Naming the list, its values and the count the walk needs (``last_index``).

        """
        if self.terrain.type != 'rough':
            return
        steps = last_index - first_index
        landing = f'{steps} step' + ('' if steps == 1 else 's') + (
            f' from foothold {first_index}' if first_index else '')
        for name in ('terrain.foothold_heights_m', 'terrain.foothold_slopes_rad'):
            values = getattr(self.terrain, name.split('.')[1])
            if values and len(values) < last_index:
                raise PlanningError(
                    f'{name} = {list(values)}: has {len(values)} values, the walk needs '
                    f'{last_index}, one per foothold it lands on (footholds 1 to {last_index}: '
                    f'{landing})', name=name, step=max(1, len(values) + 1 - first_index))

    def foothold(self, index: int, x_m: float) -> Tuple[float, float]:
        """Return (height, slope) of foothold ``index`` (1-based landing) at ``x_m``."""
        kind = self.terrain.type
        if kind == 'rough':
            self.require_footholds(index, index - 1)
            heights = self.terrain.foothold_heights_m
            slopes = self.terrain.foothold_slopes_rad
            h = heights[index - 1] if heights else 0.0
            q = slopes[index - 1] if slopes else 0.0
            return float(h), float(q)
        return float(self.height(np.array([x_m]))[0]), 0.0

    def boxes(self) -> npt.NDArray[np.float64]:
        """Return the obstacle boxes as rows (x_start, x_end, height) in walk coordinates."""
        if self.terrain.type != 'obstacles':
            return np.zeros((0, 3))
        raw = np.asarray(self.terrain.obstacles_m, dtype=float).reshape(-1, 3)
        x0 = raw[:, 0] + self.origin_x_m
        return np.column_stack([x0, x0 + raw[:, 1], raw[:, 2]])

    def height(self, x: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Return the ground height at ``x`` (boxes excluded; rough ground: see plan checks)."""
        x = np.asarray(x, dtype=float)
        if self.terrain.type == 'stairs':
            rel = (x - self.origin_x_m) / self.step_length_m + 0.5
            risers: npt.NDArray[np.float64] = np.clip(np.floor(rel), 0, self.terrain.num_stairs)
            return risers * self.terrain.stair_height_m
        return np.zeros_like(x)


#: Footholds next to a box keep this much more than terrain.clearance_m: the swing's toe
#: lifts off and its heel comes down along curves, not straight up and down. Without it
#: (:data:`CROSSING_SLACKS_M`, tried second) the plan's sole check alone keeps the clearance.
CROSSING_SLACK_M = 0.015
CROSSING_SLACKS_M = (CROSSING_SLACK_M, 0.001)
#: Steps before a box shorter than this are the last resort (a short step from rest leaves
#: the single support little room: the swing foot leaves the floor at once).
MIN_STEP_M = 0.10
#: At most this many ways to approach each box are tried (best first).
APPROACHES_PER_BOX = 3


def place_footholds(front_x_m: float, goal_x_m: float, step_m: float,
                    boxes: npt.NDArray[np.float64], heel_m: float, toe_m: float,
                    clearance_m: float, max_step_m: float, goal_fixed: bool,
                    room_m: float = PINCH_ROOM_M) -> List[List[float]]:
    """
    Return the ways to land every step from ``front_x_m`` to the goal off every box, best first.

    No foot may stand on a box or within ``clearance_m`` of it: an ankle must keep out of
    (x_start - c - toe - s, x_end + c + heel + s), the slack s each of CROSSING_SLACKS_M in
    turn. Each interval is crossed by one step from the foothold before it to its far end,
    <= ``max_step_m``; that foothold lies anywhere from the far end less ``max_step_m`` to the
    near end, reached by equal steps (:func:`_approaches`: steps ``room_m`` clear of the pinch
    of heel + toe first, and near ``step_m``). After the last box the footholds are spread
    evenly (:func:`_even`). Unless ``goal_fixed`` (a goal the hip must reach), the goal moves to
    whole steps of ``step_m`` past the last box crossed (at least one); a fixed goal inside an
    interval is refused.

    Returns
    -------
    list of list of float
        Landing x of each step: the best approach of every box, then the next best of one
        box at a time; those with steps clear of the pinch and not short first, then those
        of the first slack.

    Raises
    ------
    PlanningError
        Naming the box and why: the start stands on it, the goal is on it, or the step across
        it is longer than ``max_step_m`` (with the first slack).

    """
    ranked: List[Tuple[Tuple[int, int], List[float]]]
    first_error: PlanningError | None
    ranked, first_error = [], None
    for order, slack in enumerate(CROSSING_SLACKS_M):
        try:
            ranked += [((kind, order), xs) for kind, xs in _placements(
                front_x_m, goal_x_m, step_m, boxes, heel_m, toe_m, clearance_m, max_step_m,
                goal_fixed, slack, room_m)]
        except PlanningError as exc:
            first_error = first_error or exc
    if not ranked:
        raise cast(PlanningError, first_error)
    choices: List[List[float]] = []
    for _, xs in sorted(ranked, key=lambda r: r[0]):
        if xs not in choices:
            choices.append(xs)
    return choices


def box_step_choices(params: GaitParams, front_x_m: float, origin_x_m: float,
                     steps_m: Sequence[float], goal_fixed: bool) -> List[Tuple[float, ...]]:
    """
    Return the step lengths of a walk of ``steps_m`` moved off its boxes, best first.

    The walk starts with the front foot at ``front_x_m`` on ground whose x are measured from
    ``origin_x_m``; the ways are :func:`place_footholds`' (a fixed goal: ``goal_fixed``).
    """
    ground = Ground(params.terrain, origin_x_m, params.step.length_m)
    foot = params.foot
    return [tuple(np.diff([front_x_m] + xs).tolist()) for xs in place_footholds(
        front_x_m, front_x_m + sum(steps_m), params.step.length_m, ground.boxes(),
        foot.heel_length_m, foot.toe_length_m, params.terrain.clearance_m,
        params.step.max_length_m, goal_fixed, pinch_room_m(params))]


def _placements(front_x_m: float, goal_x_m: float, step_m: float,
                boxes: npt.NDArray[np.float64], heel_m: float, toe_m: float, clearance_m: float,
                max_step_m: float, goal_fixed: bool, slack_m: float,
                room_m: float) -> List[Tuple[int, List[float]]]:
    """Return :func:`place_footholds`' choices with the slack ``slack_m``, as (kind, xs)."""
    zones: List[Tuple[float, float, List[int]]] = []
    for k, (x0, x1, h) in sorted(enumerate(boxes, 1), key=lambda kb: kb[1][0]):
        lo = x0 - clearance_m - toe_m - slack_m
        hi = x1 + clearance_m + heel_m + slack_m
        if zones and lo < zones[-1][1]:
            zones[-1] = (zones[-1][0], max(hi, zones[-1][1]), zones[-1][2] + [k])
        else:
            zones.append((lo, hi, [k]))

    def name(ks: Sequence[int]) -> str:
        return ' and '.join(f'box {k} ({boxes[k - 1][0]:.3f}-{boxes[k - 1][1]:.3f} m, '
                            f'{boxes[k - 1][2]:.3f} m high)' for k in ks)

    def too_near(which: str, x: float, ks: Sequence[int], rule: str) -> str:
        """Say how far the foot at ``x`` is from the nearest box of ``ks``, and the rule."""
        gap, k = min((_foot_gap(x, boxes[k - 1], heel_m, toe_m), k) for k in ks)
        x0, x1, _ = boxes[k - 1]
        edge = x0 if x < 0.5 * (x0 + x1) else x1
        return (f'{which} at {x:.3f} m (the foot from {x - heel_m:.3f} to {x + toe_m:.3f} m) '
                f'is {gap:.3f} m from the box at {edge:.3f} m, {name([k])}'
                f'{" (they overlap)" if gap < 0.0 else ""}: {rule}')

    goal = goal_x_m
    for lo, hi, ks in zones:
        if lo + slack_m < front_x_m < hi - slack_m:
            raise PlanningError('step 1: ' + too_near(
                'foothold 0 (the feet standing)', front_x_m, ks,
                f'a foot keeps terrain.clearance_m = {clearance_m:g} from a box'),
                name='terrain.obstacles_m', step=1)
        if lo < goal < hi:
            if goal_fixed:
                raise PlanningError(f'the walk would end with the feet at {goal:.3f} m: '
                                    + too_near('the last foothold', goal, ks,
                                               f'a foothold keeps terrain.clearance_m + '
                                               f'{CROSSING_SLACK_M:g} m = '
                                               f'{clearance_m + CROSSING_SLACK_M:g} m from a '
                                               f'box') + '; choose another goal',
                                    name='terrain.obstacles_m')
            goal = hi
    crossed = [hi for lo, hi, _ in zones if front_x_m < hi and lo < goal]
    if crossed and not goal_fixed:
        # A free goal ends whole steps past the last box: the last half step (the rear foot
        # coming beside) then does not cross it too, and no step is cut short.
        goal = crossed[-1] + step_m * max(1, round((goal - crossed[-1]) / step_m))
    ahead = [(lo, hi, ks) for lo, hi, ks in zones if hi > front_x_m and lo < goal]
    # The approaches of each box depend only on where the box before is left (its far end).
    options: List[List[Approach]]
    options, landed = [], 0
    for i, (lo, hi, ks) in enumerate(ahead):
        anchor = front_x_m if i == 0 else ahead[i - 1][1]
        if hi - lo > max_step_m + 1e-12:
            _too_long(landed + 2, f'{name(ks)} cannot be stepped over: the step across it (box, '
                      f'2 x terrain.clearance_m and the foot) is', hi - lo, max_step_m)
        ways = _approaches(anchor, lo, hi, step_m, max_step_m, heel_m + toe_m, room_m)
        if not ways:
            _too_long(landed + 1, f'{name(ks)} is too near the foothold at {anchor:.3f} m for a '
                      f'step before it and too far for one across it:', hi - anchor, max_step_m)
        options.append(ways)
        landed += len(ways[0][1]) + 1
    picks = [[0] * len(options)] + [[int(j == i) * r for j in range(len(options))]
                                    for i in range(len(options))
                                    for r in range(1, len(options[i]))]
    out: List[Tuple[int, List[float]]] = []
    for pick in picks:
        xs: List[float]
        xs, kind = [], 0
        for ways, r, (lo, hi, ks) in zip(options, pick, ahead):
            kind = max(kind, ways[r][0])
            xs += list(ways[r][1]) + [hi]
        anchor = ahead[-1][1] if ahead else front_x_m
        if goal - anchor < MIN_STEP_M and xs:
            xs[-1] = goal if goal > xs[-1] else xs[-1]
        elif goal > anchor + 1e-12:
            xs += _even(anchor, goal, step_m, max_step_m, heel_m + toe_m, room_m)[:-1] + [goal]
        out.append((kind, xs))
    return out


def _approaches(anchor_m: float, lo_m: float, hi_m: float, step_m: float, max_step_m: float,
                pinch_m: float, room_m: float) -> List[Approach]:
    """
    Return the footholds from ``anchor_m`` up to a box crossed from ``lo_m`` to ``hi_m``.

    The last foothold before the box lies from ``hi_m - max_step_m`` to ``lo_m``; it is
    reached by ``m`` equal steps (0: the box is crossed from ``anchor_m``). Best first: steps
    clear of the pinch (:func:`~.footsteps.leaves_room`) and at least MIN_STEP_M long before
    shorter ones, then the steps nearest ``step_m``; at most APPROACHES_PER_BOX of them, as
    (kind, footholds): kind 0 clear and not short, 1 short, 2 in the pinch.
    """
    near, far = lo_m - anchor_m, max(hi_m - max_step_m, anchor_m) - anchor_m
    ranked: List[Tuple[Tuple[int, float, int], Tuple[float, ...]]] = []
    if far <= 1e-12:
        ranked.append(((0, 0.0, 0), ()))
    for m in range(1, int(near / 1e-3) + 1 if near >= far - 1e-12 else 1):
        # the length within [far, near] / m nearest step_m, clear of the pinch if it can be
        lengths = [min(max(step_m, far / m), near / m)]
        for edge in (pinch_m - room_m, pinch_m + room_m):
            if far / m - 1e-12 <= edge <= near / m + 1e-12:
                lengths.append(edge)
        for s in lengths:
            if s <= 1e-3 or s > max_step_m + 1e-12:
                continue
            clear = leaves_room(s, pinch_m, room_m)
            rank = (0 if clear and s >= MIN_STEP_M - 1e-12 else 1 if clear else 2,
                    abs(s - step_m), m)
            ranked.append((rank, tuple(anchor_m + s * j for j in range(1, m + 1))))
        if near / m < MIN_STEP_M / 2:
            break
    ranked.sort(key=lambda r: r[0])
    out: List[Approach] = []
    for rank, xs in ranked:
        if xs not in [o[1] for o in out]:
            out.append((rank[0], xs))
    return out[:APPROACHES_PER_BOX]


def _foot_gap(x_m: float, box: npt.NDArray[np.float64], heel_m: float, toe_m: float) -> float:
    """Return the distance from the foot (ankle at ``x_m``) to ``box`` (< 0: they overlap)."""
    x0, x1, _ = box
    return float(max(x0 - (x_m + toe_m), (x_m - heel_m) - x1))


def _too_long(step: int, what: str, length_m: float, max_step_m: float) -> NoReturn:
    """Raise the PlanningError of a step that would be longer than step.max_length_m."""
    raise PlanningError(f'step {step}: {what} {length_m:.3f} m > step.max_length_m = '
                        f'{max_step_m:g}', name='step.max_length_m', step=step)


def _even(a: float, b: float, step_m: float, max_step_m: float, pinch_m: float,
          room_m: float) -> List[float]:
    """
    Return the footholds after ``a`` up to ``b``, evenly spaced.

    As many steps as ``step_m`` makes nearest, none longer than ``max_step_m``: a much shorter
    step would leave almost no double support between the rear toe and the front heel. A step
    that does not :func:`~.footsteps.leaves_room` about ``pinch_m`` (heel + toe, where the rear
    toe meets the front heel) by ``room_m`` leaves the double support too thin for the ZMP's
    margin: one step fewer, or one to three more, are taken instead where their steps are
    clear of it.
    """
    if b <= a:
        return []
    shortest = max(int(np.ceil((b - a) / max_step_m - 1e-9)), 1)
    n = max(shortest, int(round((b - a) / step_m)))
    for m in (n, n - 1, n + 1, n + 2, n + 3):
        if m >= shortest and leaves_room((b - a) / m, pinch_m, room_m):
            n = m
            break
    return [a + (b - a) * j / n for j in range(1, n + 1)]
