"""ZMP models, support interval, margins and the hip-offset optimiser (SPEC 8)."""

from biped_gait_planner.core.params import GaitParams
from biped_gait_planner.core.stability import GRAVITY_M_S2, optimize_offsets
from biped_gait_planner.core.walk import plan_walk
import numpy as np
import pytest


@pytest.fixture(scope='module')
def walk():
    return plan_walk(GaitParams())


def test_point_zmp_is_the_cart_table_formula(walk):
    s = walk.sample(np.linspace(0.0, walk.duration_s, 777))
    x, z, ddx, ddz = s.position[:, 6], s.position[:, 7], s.acceleration[:, 6], s.acceleration[:, 7]
    np.testing.assert_allclose(s.zmp_x_m, x - z * ddx / (ddz + GRAVITY_M_S2), atol=1e-12)
    rest = walk.sample([0.0, walk.duration_s])
    np.testing.assert_allclose(rest.zmp_x_m, rest.position[:, 6], atol=1e-12)


def test_multibody_with_massless_legs_is_the_point_model():
    light = GaitParams().with_overrides({'zmp.model': 'multibody', 'mass.thigh_kg': 1e-9,
                                         'mass.shank_kg': 1e-9, 'mass.foot_kg': 1e-9})
    heavy = light.with_overrides({'mass.thigh_kg': 2.0, 'mass.shank_kg': 1.5,
                                  'mass.foot_kg': 0.5})
    t = np.linspace(0.0, 5.0, 300)
    point = plan_walk(GaitParams()).sample(t).zmp_x_m
    np.testing.assert_allclose(plan_walk(light).sample(t).zmp_x_m, point, atol=1e-8)
    assert np.abs(plan_walk(heavy).sample(t).zmp_x_m - point).max() > 1e-3


def test_support_interval_follows_the_contact_phases(walk):
    t = np.array([0.0, 0.05, 0.5, 0.95, 1.2])
    (lo_l, hi_l), (lo_r, hi_r) = walk.contacts(t)
    # standing: both feet flat from heel to toe
    assert (lo_l[0], hi_l[0]) == pytest.approx((-0.08, 0.08))
    # right foot in toe-off: touches at its toe only
    assert lo_r[1] == pytest.approx(hi_r[1]) == pytest.approx(0.08)
    # single support on the left foot
    assert np.isnan(lo_r[2]) and (lo_l[2], hi_l[2]) == pytest.approx((-0.08, 0.08))
    # right heel strike while the left toe pushes off
    assert lo_r[3] == pytest.approx(hi_r[3]) == pytest.approx(0.17)
    assert lo_l[3] == pytest.approx(0.08)
    assert np.isnan(lo_l[4]) and (lo_r[4], hi_r[4]) == pytest.approx((0.17, 0.33))


def test_table1_offsets_put_the_zmp_outside_and_the_optimiser_fixes_it(walk):
    assert walk.stability.margin_m < 0.0
    result = optimize_offsets(GaitParams())
    assert result.initial_margin_m == pytest.approx(walk.stability.margin_m, abs=2e-3)
    assert result.margin_m > 0.0 > result.initial_margin_m
    assert 0.0 < result.liftoff_offset_m < 0.125 and 0.0 < result.touchdown_offset_m < 0.125
    assert abs(result.liftoff_offset_m - 0.09) < 0.01
    assert abs(result.touchdown_offset_m - 0.09) < 0.01
    # the optimum is a local maximum: nearby offsets are not better
    for dx, dy in ((0.005, 0), (-0.005, 0), (0, 0.005), (0, -0.005)):
        trial = GaitParams().with_overrides({
            'hip.liftoff_offset_m': result.liftoff_offset_m + dx,
            'hip.touchdown_offset_m': result.touchdown_offset_m + dy,
            'walk.num_steps': 3})
        assert plan_walk(trial).stability.margin_m <= result.margin_m + 1e-4


def test_plan_with_optimize_offsets_reports_margins_and_offsets():
    plan = plan_walk(GaitParams().with_overrides({'hip.optimize_offsets': True}))
    assert plan.stability.margin_m > 0.0 > plan.stability.initial_margin_m
    assert plan.params.hip.liftoff_offset_m == pytest.approx(plan.stability.liftoff_offset_m)
    assert plan.summary['initial_margin_m'] == plan.stability.initial_margin_m
    assert np.isfinite(plan.stability.double_support_margin_m)
