"""ZMP models, support interval, margins and the hip-offset optimiser (SPEC 8)."""

from biped_gait_planner.core.body import shipped_body
from biped_gait_planner.core.dynamics import GRAVITY_M_S2
from biped_gait_planner.core.errors import ParameterError
from biped_gait_planner.core.params import GaitParams
from biped_gait_planner.core.planner import optimize_offsets, plan_walk
import numpy as np
import pytest

#: These tests are of the sagittal walk (walk.lateral false) and its planar robot.
SAGITTAL = GaitParams().with_overrides({'walk.lateral': False})


#: The paper's walk: Table I's hip offsets, the point-mass ZMP (SPEC 8).
PAPER = SAGITTAL.with_overrides({'hip.mode': 'offsets', 'zmp.model': 'point',
                                 'walk.allow_infeasible': True})


@pytest.fixture(scope='module')
def walk():
    return plan_walk(PAPER)


def test_point_zmp_is_the_cart_table_formula(walk):
    s = walk.sample(np.linspace(0.0, walk.duration_s, 777))
    x, z, ddx, ddz = s.position[:, 6], s.position[:, 7], s.acceleration[:, 6], s.acceleration[:, 7]
    np.testing.assert_allclose(s.zmp_x_m, x - z * ddx / (ddz + GRAVITY_M_S2), atol=1e-12)
    rest = walk.sample([0.0, walk.duration_s])
    np.testing.assert_allclose(rest.zmp_x_m, rest.position[:, 6], atol=1e-12)


def test_multibody_model_is_the_urdf_and_mass_parameters_must_equal_it():
    body = shipped_body()
    assert [link.mass_kg for link in body.links] == [10.0, 2.0, 1.5, 0.5]
    assert body.total_mass_kg == pytest.approx(18.0)
    with pytest.raises(ParameterError) as info:
        SAGITTAL.with_overrides({'mass.thigh_kg': 2.5})
    assert info.value.name == 'mass.thigh_kg'
    assert 'must equal the thigh mass of the URDF (2' in str(info.value)
    # the point model describes no bodies: any mass is accepted there
    SAGITTAL.with_overrides({'zmp.model': 'point', 'mass.thigh_kg': 2.5})


def test_multibody_zmp_differs_from_the_point_model_by_the_legs():
    t = np.linspace(0.0, 5.0, 300)
    point = plan_walk(PAPER).sample(t).zmp_x_m
    multibody = plan_walk(PAPER.with_overrides({'zmp.model': 'multibody'})).sample(t).zmp_x_m
    assert np.abs(multibody - point).max() > 1e-2
    # standing still, both are the centre of mass: the hip's for the point model, ahead of
    # it for the robot, whose knees bend forward
    assert point[0] == pytest.approx(0.0, abs=1e-12)
    assert 0.01 < multibody[0] < 0.05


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


def test_table1_offsets_put_the_zmp_outside_and_the_optimiser_improves_the_whole_walk(walk):
    assert walk.stability.margin_m < 0.0
    result = optimize_offsets(PAPER)
    whole = min(walk.stability.margin_m, walk.stability.double_support_margin_m)
    assert result.initial_margin_m == pytest.approx(whole, abs=2e-3)
    assert result.margin_m > result.initial_margin_m + 0.01
    assert 0.0 < result.liftoff_offset_m < 0.125 and 0.0 < result.touchdown_offset_m < 0.125
    # the optimum is a local maximum: nearby offsets are not better
    for dx, dy in ((0.005, 0), (-0.005, 0), (0, 0.005), (0, -0.005)):
        trial = PAPER.with_overrides({
            'hip.liftoff_offset_m': result.liftoff_offset_m + dx,
            'hip.touchdown_offset_m': result.touchdown_offset_m + dy,
            'walk.num_steps': 3})
        st = plan_walk(trial).stability
        assert min(st.margin_m, st.double_support_margin_m) <= result.margin_m + 1e-4


@pytest.mark.parametrize('setting', [{'hip.optimize_offsets': True}, {'hip.mode': 'optimized'}])
def test_plan_with_optimized_offsets_reports_margins_and_offsets(setting):
    plan = plan_walk(PAPER.with_overrides(setting))
    st = plan.stability
    assert min(st.margin_m, st.double_support_margin_m) > st.initial_margin_m
    assert plan.params.hip.liftoff_offset_m == pytest.approx(st.liftoff_offset_m)
    assert plan.params.hip.liftoff_offset_m != PAPER.hip.liftoff_offset_m
    assert plan.summary['initial_margin_m'] == st.initial_margin_m
