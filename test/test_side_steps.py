"""
Side steps and steps back: a 3D walk goes to a goal's x and y, facing +x (walking in the plane).

The footholds' y (:func:`side_landings`) keep the step limits and never bring the feet closer
than at rest; the planned walk ends standing at the goal, keeps the exact ZMP 15 mm inside its
support (MuJoCo inverse dynamics, 1 kHz) and walks free-standing in MuJoCo. A walk along x is
the special case: the same plan, bit for bit, whether or not its goal y is given.
"""

import re

from biped_gait_planner.core.errors import ParameterError
from biped_gait_planner.core.footsteps import side_landings, StepRules
from biped_gait_planner.core.params import GaitParams
from biped_gait_planner.core.planner import plan_from_request, plan_walk
from biped_gait_planner.core.stability import contact_points
from biped_gait_planner.core.walk import BoundaryState
import numpy as np
import pytest

PARAMS = GaitParams()
HALF = 0.5 * PARAMS.leg.hip_width_m
LEFT_Y, RIGHT_Y, HIP_X, HIP_Y = 9, 10, 6, 11
GOALS = [(0.0, 0.3), (1.0, 0.5), (0.5, -0.2), (1.5, 0.3)]


def _alternating(first, n):
    return [first if s % 2 == 0 else 1 - first for s in range(n)]


def test_side_landings_keep_the_limits_and_end_at_the_goal():
    width, most = 0.12, 0.06
    for goal in (0.3, -0.3, 0.07, 0.5):
        first = 1 if goal > 0 else 0
        landings = None
        for n in range(1, 40):
            landings = side_landings((HALF, -HALF), goal, _alternating(first, n), width, most)
            if landings is not None:
                break
        assert landings is not None
        y = [HALF, -HALF]
        for s, foot in enumerate(_alternating(first, n)):
            assert abs(landings[s] - y[foot]) <= most + 1e-9
            y[foot] = landings[s]
            assert y[0] - y[1] >= width - 1e-9   # never closer than at rest
        assert y == pytest.approx([goal + HALF, goal - HALF], abs=1e-12)
        # One swing fewer cannot do it.
        assert side_landings((HALF, -HALF), goal, _alternating(first, n - 1), width, most) is None


def test_side_landings_of_a_walk_along_x_stay_where_the_feet_are():
    landings = side_landings((HALF, -HALF), 0.0, _alternating(1, 7), 0.12, 0.06)
    assert landings == [-HALF, HALF] * 3 + [-HALF]


@pytest.mark.parametrize('goal', GOALS)
def test_a_side_walk_ends_standing_at_the_goal_and_keeps_the_rules(goal):
    plan = plan_walk(PARAMS, goal_x_m=goal[0], goal_y_m=goal[1])
    end = plan.positions(np.array([plan.duration_s]))[0]
    assert end[HIP_X] == pytest.approx(goal[0], abs=1e-9)
    assert end[HIP_Y] == pytest.approx(goal[1], abs=1e-9)
    assert end[[LEFT_Y, RIGHT_Y]] == pytest.approx([goal[1] + HALF, goal[1] - HALF], abs=1e-9)
    assert end[0] == pytest.approx(end[3], abs=1e-9)   # side by side
    t = plan.grid(1000.0)
    s = plan.sample(t, efforts=False)
    y = s.position[:, [LEFT_Y, RIGHT_Y]]
    assert (y[:, 0] - y[:, 1] >= PARAMS.leg.hip_width_m - 1e-9).all()
    # A foot moves sideways only in the air, at most step.max_side_m a swing.
    points = contact_points(plan, t, s.position)
    for foot in range(2):
        moving = np.abs(s.velocity[:, LEFT_Y + foot]) > 1e-9
        assert np.isnan(points[foot][0][moving]).all()
        assert np.abs(np.diff(y[:, foot])).sum() <= \
            PARAMS.step.max_side_m * plan.swing_feet.count(foot) + 1e-9
    assert plan.min_margin_m >= 0.015
    assert np.abs(s.velocity[[0, -1]]).max() <= 1e-9


def test_a_walk_to_the_side_of_the_start_needs_no_step_ahead():
    plan = plan_walk(PARAMS, goal_x_m=0.0, goal_y_m=0.3)
    assert {round(f.x_m, 12) for f in plan.footholds} == {0.0}
    assert plan.num_steps == 10   # 0.3 m at 0.06 m a step, the trailing foot closing up


def test_a_walk_to_the_right_is_the_mirror_of_one_to_the_left():
    left = plan_walk(PARAMS, goal_x_m=1.0, goal_y_m=0.3)
    right = plan_walk(PARAMS, goal_x_m=1.0, goal_y_m=-0.3)
    t = left.grid(200.0)
    a, b = left.positions(t), right.positions(t)
    np.testing.assert_allclose(a[:, [LEFT_Y, RIGHT_Y, HIP_Y]], -b[:, [RIGHT_Y, LEFT_Y, HIP_Y]],
                               atol=1e-9)
    np.testing.assert_allclose(a[:, [0, 1, 3, 4]], b[:, [3, 4, 0, 1]], atol=1e-9)
    assert left.min_margin_m == pytest.approx(right.min_margin_m, abs=1e-6)


def test_a_walk_along_x_is_the_same_plan_with_or_without_its_goal_y():
    a = plan_walk(PARAMS, goal_x_m=1.3)
    b = plan_walk(PARAMS, goal_x_m=1.3, goal_y_m=0.0)
    t = a.grid(500.0)
    assert np.array_equal(a.sample(t).joint_position, b.sample(t).joint_position)
    assert 'goal_y_m' not in a.request and 'start_y_m' not in a.request


def test_a_walk_from_a_start_off_the_axis_replans_from_its_request():
    plan = plan_walk(PARAMS, start_x_m=0.5, start_y_m=-0.2, goal_x_m=1.0, goal_y_m=0.1)
    again = plan_from_request(plan.request)
    t = plan.grid(500.0)
    assert np.array_equal(plan.positions(t), again.positions(t))
    start = plan.positions(np.array([0.0]))[0]
    assert start[[HIP_Y, LEFT_Y, RIGHT_Y]] == pytest.approx([-0.2, -0.2 + HALF, -0.2 - HALF])


def test_a_takeover_to_a_goal_to_the_side_is_continuous_and_ends_there():
    first = plan_walk(PARAMS)
    state = first.boundary_state(3.0)
    again = BoundaryState.from_mapping(state.to_mapping())
    assert (again.rear.y_m, again.front.y_m) == (state.rear.y_m, state.front.y_m)
    second = plan_walk(PARAMS, start=again, goal_x_m=3.0, goal_y_m=0.25)
    end = second.positions(np.array([second.duration_s]))[0]
    assert end[[HIP_X, HIP_Y]] == pytest.approx([3.0, 0.25], abs=1e-9)
    before = first.sample(np.array([state.time_s]))
    after = second.sample(np.array([0.0]))
    np.testing.assert_allclose(after.position, before.position, atol=1e-9)
    np.testing.assert_allclose(after.velocity, before.velocity, atol=1e-7)
    assert second.min_margin_m >= 0.015


def test_the_planar_robot_refuses_a_goal_off_the_axis_naming_walk_lateral():
    params = PARAMS.with_overrides({'walk.lateral': False})
    with pytest.raises(ParameterError, match='walk.lateral is false') as info:
        plan_walk(params, goal_x_m=1.0, goal_y_m=0.3)
    assert info.value.name == 'goal_y_m'


def test_a_walk_back_takes_flat_steps_of_at_most_step_max_back_m():
    plan = plan_walk(PARAMS, goal_x_m=-0.5)
    xs = [f.x_m for f in plan.footholds]
    assert plan.num_steps == 5 and np.diff(xs[1:]) == pytest.approx([-0.1] * 5)
    t = plan.grid(1000.0)
    s = plan.sample(t, efforts=False)
    assert np.abs(s.position[:, [2, 5]]).max() == 0.0   # the feet never roll
    end = s.position[-1]
    assert (end[HIP_X], end[HIP_Y]) == pytest.approx((-0.5, 0.0), abs=1e-9)
    # A foot that does not roll touches with its whole sole until it lifts off.
    points = contact_points(plan, t, s.position)
    down = ~np.isnan(points[0][0])
    width = points[0][2][down] - points[0][0][down]
    assert width == pytest.approx(PARAMS.foot.heel_length_m + PARAMS.foot.toe_length_m)
    assert plan.min_margin_m >= 0.015


def test_steps_back_keep_their_limit_and_a_walk_back_may_side_step():
    rules = StepRules.of(PARAMS)
    assert rules.allows([-0.1, -0.05]) and not rules.allows([-0.11])
    plan = plan_walk(PARAMS, goal_x_m=-0.5, goal_y_m=0.2)
    end = plan.positions(np.array([plan.duration_s]))[0]
    assert (end[HIP_X], end[HIP_Y]) == pytest.approx((-0.5, 0.2), abs=1e-9)
    assert plan.min_margin_m >= 0.015


@pytest.mark.parametrize('overrides, says', [
    ({'walk.lateral': False}, 'the planar robot (walk.lateral false) walks forward only'),
    ({'terrain.type': 'stairs'}, 'walking backwards is on level ground only'),
])
def test_a_goal_behind_is_refused_where_no_walk_back_is_planned(overrides, says):
    with pytest.raises(ParameterError, match=re.escape(says)) as info:
        plan_walk(PARAMS.with_overrides(overrides), goal_x_m=-0.5)
    assert info.value.name == 'goal_x_m'


def check_exact_margin_and_simulation(plan, label):
    """
    Assert the exact ZMP keeps 15 mm and the walk walks in MuJoCo within 30 mm of the plan.

    Returns the :class:`~biped_gait_planner.sim.simulate3d.SimReport3D` (``label`` names the
    walk in the printed figures).
    """
    from biped_gait_planner.sim.simulate3d import simulate_3d
    from test_contact_overlap import _exact_margin_m
    margin = _exact_margin_m(plan).min()
    report = simulate_3d(plan)
    print(f'[{label}]: exact margin {1e3 * margin:.1f} mm; {report.describe()}')
    assert margin >= 0.015
    assert not report.fell, report.describe()
    assert report.simulated_until_s >= report.walk_duration_s
    assert report.base_x_error_m <= 0.030 and report.base_y_error_m <= 0.030
    return report


@pytest.mark.parametrize('goal', [(0.0, 0.3), (1.0, 0.5), (-0.5, 0.0)])
def test_a_side_walk_keeps_its_exact_margin_and_walks_in_simulation(goal):
    check_exact_margin_and_simulation(plan_walk(PARAMS, goal_x_m=goal[0], goal_y_m=goal[1]),
                                      f'side steps to {goal}')
