"""
Obstacles a walk steps over, and risers it keeps clear of (issue 11, SPEC 15 and 16).

Footholds move so that no foot stands on a box or within ``terrain.clearance_m`` of it, and
every sole point passes every box and riser edge with that clearance. The clearance is
measured here on the sampled plan (heel, toe and three sole points at 1 kHz), not taken from
the planner's own report; the margin is the exact ZMP's (MuJoCo inverse dynamics), 15 mm
inside the support wherever a 5 cm box stands from 0.20 to 1.30 m.
"""

from biped_gait_planner.core.errors import PlanningError
from biped_gait_planner.core.lateral import LEAD_IN_S
from biped_gait_planner.core.params import GaitParams
from biped_gait_planner.core.planner import plan_from_request, plan_walk
from biped_gait_planner.core.step import foot_geometry
from biped_gait_planner.core.terrain import place_footholds
from biped_gait_planner.sim.simulate import simulate
from biped_gait_planner.sim.simulate3d import simulate_3d
import numpy as np
import pytest
from test_contact_overlap import _exact_margin_m

#: These tests are of the sagittal walk (walk.lateral false) and its planar robot.
SAGITTAL = GaitParams().with_overrides({'walk.lateral': False})

CLEARANCE_M = 0.02


def _box_walk(x0_m, height_m=0.05, length_m=0.05, **extra):
    return plan_walk(SAGITTAL.with_overrides(dict(
        {'terrain.type': 'obstacles', 'terrain.obstacles_m': [x0_m, length_m, height_m]},
        **extra)))


def _sole_points(plan):
    t = plan.grid(1000.0)
    pos = plan.sample(t).position
    g = foot_geometry(plan.params)
    along = np.linspace(-g.heel_length_m, g.toe_length_m, 5)
    return [g.sole_point(pos[:, c, None], pos[:, c + 1, None], pos[:, c + 2, None], along)
            for c in (0, 3)]


def _distance_to_box(sx, sz, x0, x1, top):
    dx = np.maximum(np.maximum(x0 - sx, sx - x1), 0.0)
    dz = np.maximum(sz - top, 0.0)
    return np.where((dx == 0.0) & (dz == 0.0), -1.0, np.hypot(dx, dz))


#: Every 2 cm from 20 cm ahead of the standing feet (an 8 cm gap to their toes) to 1.30 m,
#: both robots.
POSITIONS_M = [(lateral, round(0.20 + 0.02 * i, 2)) for lateral in (False, True)
               for i in range(56)]
#: Walked in MuJoCo as well: sagittal walks that lead in, the 3D walk of the least margin
#: (16.6 mm) and the one that strays farthest from its plan (22 mm in y: its stance foot turns
#: in the long step across the box).
SIMULATED_M = [(False, 0.20), (False, 0.32), (True, 0.56), (True, 0.42)]
#: A walk in simulation is never farther than this from its plan (the pelvis, x and y).
OFF_PLAN_M = 0.040


@pytest.mark.parametrize('lateral,x0_m', POSITIONS_M)
def test_a_5cm_box_is_stepped_over_with_clearance_and_margin(lateral, x0_m):
    plan = _box_walk(x0_m, **{'walk.lateral': lateral})
    assert _exact_margin_m(plan).min() >= 0.015   # MuJoCo's inverse dynamics, 1 kHz
    x1 = x0_m + 0.05
    g = foot_geometry(plan.params)
    for f in plan.footholds:   # no foot stands on the box or within the clearance
        assert f.x_m + g.toe_length_m <= x0_m - CLEARANCE_M + 1e-9 or \
            f.x_m - g.heel_length_m >= x1 + CLEARANCE_M - 1e-9
    assert plan.footholds[-1].x_m > x1   # crossed, not walked up to
    steps = np.diff([f.x_m for f in plan.footholds[1:]])
    assert steps.max() <= plan.params.step.max_length_m + 1e-9
    for sx, sz in _sole_points(plan):
        assert _distance_to_box(sx, sz, x0_m, x1, 0.05).min() >= CLEARANCE_M - 1e-6
    assert plan.infeasibility is None


def test_the_sagittal_walk_leads_in_only_where_its_steps_leave_too_little_room():
    led = _box_walk(0.20)
    assert led.lead_s == LEAD_IN_S           # the first single support needs the hip moved
    assert _box_walk(0.60).lead_s == 0.0     # the paper's walk, starting at once
    assert plan_walk(SAGITTAL).lead_s == 0.0
    assert led.swing_start_s[0] == LEAD_IN_S
    again = plan_from_request(led.request)   # as a bag's request re-plans it
    t = led.grid(1000.0)
    assert again.lead_s == LEAD_IN_S and again.duration_s == led.duration_s
    assert np.array_equal(again.sample(t).position, led.sample(t).position)


def test_a_box_too_long_to_step_over_is_refused_naming_it():
    with pytest.raises(PlanningError) as info:
        _box_walk(0.6, length_m=0.3)
    text = str(info.value)
    assert 'box 1 (0.600-0.900 m, 0.050 m high) cannot be stepped over' in text
    assert info.value.name == 'step.max_length_m'
    # a longer step allowed by step.max_length_m crosses it... if the legs reach: they do not
    with pytest.raises((PlanningError, Exception)):
        _box_walk(0.6, length_m=0.3, **{'step.max_length_m': 0.6})


def test_a_box_at_the_feet_is_refused_naming_it():
    with pytest.raises(PlanningError, match=r'foothold 0 \(the feet standing\) at 0\.000 m .* '
                                            r'is -0\.030 m from the box at 0\.050 m, box 1 '
                                            r'\(0\.050-0\.100 m, 0\.050 m high\)'):
        _box_walk(0.05)


def test_a_goal_on_a_box_is_refused_when_the_hip_must_reach_it():
    params = SAGITTAL.with_overrides({'terrain.type': 'obstacles',
                                      'terrain.obstacles_m': [1.0, 0.05, 0.05]})
    with pytest.raises(PlanningError, match='choose another goal'):
        plan_walk(params, goal_x_m=1.02)


def test_every_sole_point_keeps_the_clearance_from_every_riser():
    plan = plan_walk(SAGITTAL.with_overrides({
        'terrain.type': 'stairs', 'terrain.stair_height_m': 0.04, 'terrain.num_stairs': 4}))
    risers = [((i - 0.5) * 0.25, i * 0.04) for i in range(1, 5)]
    for sx, sz in _sole_points(plan):
        for x, top in risers:
            assert _distance_to_box(sx, sz, x, x, top).min() >= CLEARANCE_M - 1e-6


@pytest.mark.parametrize('x0_m', [round(0.20 + 0.02 * i, 2) for i in range(56)])
def test_every_way_of_crossing_a_box_keeps_the_rules(x0_m):
    # Each choice the planner may try: steps <= step.max_length_m, no foot on the box or
    # within the clearance, the box crossed by one step, and the best choices first.
    g = foot_geometry(SAGITTAL)
    choices = place_footholds(0.0, 1.5, 0.25, [[x0_m, x0_m + 0.05, 0.05]], g.heel_length_m,
                              g.toe_length_m, CLEARANCE_M, 0.35, goal_fixed=False)
    assert len(choices) >= 2
    for xs in choices:
        steps = np.diff([0.0] + xs)
        assert steps.min() > 0.0 and steps.max() <= 0.35 + 1e-9
        for x in xs:
            assert x + g.toe_length_m <= x0_m - CLEARANCE_M + 1e-9 or \
                x - g.heel_length_m >= x0_m + 0.05 + CLEARANCE_M - 1e-9
        assert sum(1 for a, b in zip([0.0] + xs, xs) if a < x0_m < b) == 1
    best = np.diff([0.0] + choices[0])
    # the steps before the box are clear of the pinch (heel + toe +- 5 cm) where they can be
    before = best[:int(np.searchsorted(choices[0], x0_m))]
    if x0_m >= 0.24:
        assert all(abs(s - 0.16) >= 0.05 - 1e-9 for s in before), best


@pytest.mark.parametrize('lateral,x0_m', SIMULATED_M)
def test_a_box_walk_walks_in_simulation(lateral, x0_m):
    # The walk walks free-standing over the box in MuJoCo with the simulation's defaults.
    plan = _box_walk(x0_m, **{'walk.lateral': lateral})
    report = (simulate_3d if lateral else simulate)(plan)
    print(f'[obstacles] box at {x0_m} m, lateral {lateral}: lead-in {plan.lead_s} s; '
          f'{report.describe()}')
    assert not report.fell, report.describe()
    assert report.simulated_until_s >= report.walk_duration_s
    assert report.base_x_error_m <= OFF_PLAN_M
    assert not lateral or report.base_y_error_m <= OFF_PLAN_M
