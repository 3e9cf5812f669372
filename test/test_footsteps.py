"""The planner's choice of steps: clear of the pinch, foot angles for short swings."""

import random

from biped_gait_planner.core.errors import PlanningError
from biped_gait_planner.core.footsteps import (leaves_room, PINCH_HEADROOM_M, PINCH_ROOM_M,
                                               pinch_room_m, ROOM_MARGIN_M, step_sequences,
                                               StepRules)
from biped_gait_planner.core.params import GaitParams
from biped_gait_planner.core.planner import plan_walk
from biped_gait_planner.core.step import foot_angles
import numpy as np
import pytest
from scipy.spatial import ConvexHull

PARAMS = GaitParams()
RULES = StepRules.of(PARAMS)


def test_the_rules_of_table_i():
    assert RULES.pinch_m == pytest.approx(0.16)
    assert RULES.max_step_m == PARAMS.step.max_length_m
    # the toe-off ankle advances 0.08 (1 - cos 0.5) + 0.07 sin 0.5 = 0.0434 m, the apex is
    # 0.24 / 0.5 of the swing ahead: 0.0434 / 0.48, with 10 % to spare
    assert RULES.shortest_swing_m == pytest.approx(1.1 * 0.04336 / 0.48, rel=1e-3)


def test_sequences_reach_the_goal_clear_of_the_pinch():
    rng = random.Random(3)
    for _ in range(200):
        distance = rng.uniform(0.0, 1.0)
        count = int(np.ceil(distance / 0.25))
        for steps in step_sequences(distance, RULES, [count, count + 1, count + 2]):
            assert sum(steps) == pytest.approx(distance)
            assert all(0.0 <= s <= RULES.max_step_m
                       and abs(s - 0.16) >= RULES.pinch_room_m - 1e-9 for s in steps)


def test_equal_steps_come_first_and_one_step_is_set_apart_only_when_needed():
    assert step_sequences(0.75, RULES, [3])[0] == pytest.approx((0.25, 0.25, 0.25))
    # 0.15 m in one step pinches the support (heel + toe = 0.16 m): two steps of 0.075
    assert step_sequences(0.15, RULES, [1, 2])[0] == pytest.approx((0.075, 0.075))
    # 0.32 m in two equal steps of 0.16 pinch too: one step heel + toe - room long, the
    # other heel + toe + room
    room = RULES.pinch_room_m
    first = step_sequences(0.32, RULES, [2])[0]
    assert sorted(first) == pytest.approx([0.16 - room, 0.16 + room])
    assert not leaves_room(0.16, 0.16) and leaves_room(0.21, 0.16)
    assert not leaves_room(0.21, 0.16, room) and leaves_room(0.16 + room, 0.16, room)
    assert step_sequences(0.16, RULES, [1]) == []


def _middle_inside_m(gap_m, width_m, hip_width_m):
    """Return how far the middle of the hull of a rear toe and a front heel edge is inside."""
    ys = [-0.5 * width_m, 0.5 * width_m]
    corners = [(0.0, y - 0.5 * hip_width_m) for y in ys] + [
        (gap_m, y + 0.5 * hip_width_m) for y in ys]
    hull = ConvexHull(np.array(corners))
    middle = np.array([0.5 * gap_m, 0.0])
    return float(-(hull.equations[:, :2] @ middle + hull.equations[:, 2]).max())


def test_the_pinch_room_leaves_the_3d_double_support_its_margin_mid_way():
    sagittal = PARAMS.with_overrides({'walk.lateral': False})
    assert pinch_room_m(sagittal) == PINCH_ROOM_M
    room = pinch_room_m(PARAMS)
    assert room == RULES.pinch_room_m and room > PINCH_ROOM_M
    width, hip_width = PARAMS.foot.width_m, PARAMS.leg.hip_width_m
    assert _middle_inside_m(room, width, hip_width) == pytest.approx(
        ROOM_MARGIN_M + PINCH_HEADROOM_M, abs=1e-9)
    assert _middle_inside_m(PINCH_ROOM_M, width, hip_width) < ROOM_MARGIN_M + PINCH_HEADROOM_M
    # feet wider apart pinch more; feet too narrow for the margin keep as far as they can
    wide = PARAMS.with_overrides({'leg.hip_width_m': 0.2})
    assert _middle_inside_m(pinch_room_m(wide), width, 0.2) == pytest.approx(
        ROOM_MARGIN_M + PINCH_HEADROOM_M, abs=1e-9)
    narrow = PARAMS.with_overrides({'foot.width_m': 0.03, 'zmp.margin_y_m': 0.01})
    assert pinch_room_m(narrow) == float('inf')


def test_foot_angles_shrink_below_the_shortest_swing_only():
    full = (PARAMS.foot.toe_off_angle_rad, PARAMS.foot.heel_strike_angle_rad)
    assert foot_angles(PARAMS, 0.25) == full
    assert foot_angles(PARAMS, RULES.shortest_swing_m) == full
    half = foot_angles(PARAMS, 0.5 * RULES.shortest_swing_m)
    assert half == pytest.approx((0.5 * full[0], 0.5 * full[1]))
    assert foot_angles(PARAMS, 0.0) == (0.0, 0.0)
    flat = PARAMS.with_overrides({'foot.toe_off_angle_rad': 0.0,
                                  'foot.heel_strike_angle_rad': 0.0})
    assert foot_angles(flat, 0.01) == (0.0, 0.0)


@pytest.fixture(scope='module')
def running():
    return plan_walk(PARAMS, goal_x_m=3.0)


SHORT_TAKEOVERS = [(3.21, 0.397), (4.61, 0.417), (1.81, 0.398), (1.5, 0.336)]


@pytest.mark.parametrize('boundary_s, ahead_m', SHORT_TAKEOVERS)
def test_short_takeovers_plan_steps_with_room(running, boundary_s, ahead_m):
    # goals about 0.15 m past the front foot, the refusals of the random requests before:
    # one step of 0.15 m pinched the double support, two were too short for the foot angles
    state = running.boundary_state(boundary_s)
    plan = plan_walk(PARAMS, goal_x_m=state.rear.x_m + ahead_m, start=state)
    assert plan.min_margin_m >= PARAMS.zmp.min_margin_m
    x = [f.x_m for f in plan.footholds[1:]]
    assert x[-1] == pytest.approx(state.rear.x_m + ahead_m)
    assert all(leaves_room(b - a, RULES.pinch_m) for a, b in zip(x, x[1:]))


def test_a_refused_goal_names_the_preferred_steps_failure():
    # The paper's offsets hip leaves the support with the equal steps of 0.25 m; the other
    # steps tried are out of the legs' reach (a 0.297 m step), which is not why it is refused.
    params = PARAMS.with_overrides({'walk.lateral': False, 'hip.mode': 'offsets'})
    with pytest.raises(PlanningError, match=r'step 2: ZMP .* ahead of the front end'):
        plan_walk(params, goal_x_m=1.0)
