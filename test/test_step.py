"""One walking step: knots, methods, boundaries, contact models (SPEC 3-5)."""

from biped_gait_planner.core import interpolation as ip
from biped_gait_planner.core.errors import ParameterError
from biped_gait_planner.core.params import GaitParams, PAPER_SCHEDULE
from biped_gait_planner.core.step import foot_geometry, plan_step
import numpy as np
import pytest

TABLE_X = (0.0, 0.043353, 0.24, 0.456647, 0.5)
TABLE_Z = (0.07, 0.099785, 0.12, 0.099785, 0.07)
TABLE_PITCH = (0.0, 0.5, -0.5, 0.0)


def _step(**overrides):
    return plan_step(GaitParams().with_overrides(   # the paper's single step: its schedule
        {**PAPER_SCHEDULE, **{k.replace('__', '.'): v for k, v in overrides.items()}}))


def _jumps(pp):
    """Largest jump of position, velocity, acceleration across the inner knots."""
    return ip.knot_jumps(pp).max(axis=1)


def test_knots_match_table1_in_si():
    k = _step().swing.knots
    np.testing.assert_allclose(k.x_m, TABLE_X, atol=5e-7)
    np.testing.assert_allclose(k.z_m, TABLE_Z, atol=5e-7)
    np.testing.assert_allclose(k.pitch_rad, TABLE_PITCH, atol=1e-12)
    assert k.times_s == (0.0, 0.15, 0.5, 0.9, 1.05)


def test_errata_toe_on_ground_at_toe_off_heel_at_heel_strike():
    plan = _step()
    g = foot_geometry(plan.params)
    k = plan.swing.knots
    _, toe_z = g.toe(k.x_m[1], k.z_m[1], k.pitch_rad[1])
    _, heel_z = g.heel(k.x_m[3], k.z_m[3], k.pitch_rad[2])
    assert abs(toe_z) < 1e-12 and abs(heel_z) < 1e-12


@pytest.mark.parametrize('contact', ['knots', 'pivot'])
def test_method3_rest_meets_eq12_13_exactly(contact):
    s = _step(walk__contact=contact).sample([0.0, 1.05])
    for channel in range(3):
        assert np.abs(s[:, channel, 1]).max() < 1e-12
        assert np.abs(s[:, channel, 2]).max() < 1e-12


def test_natural_reproduces_paper_and_violates_eq12():
    s = _step(walk__contact='knots', walk__boundary='natural').sample([0.0])
    assert abs(s[0, 0, 2]) < 1e-12           # natural: zero acceleration
    assert 0.2 < s[0, 0, 1] < 0.3            # ... but x_a starts at about 0.25 m/s


def test_clamped_sets_velocity_only():
    s = _step(walk__contact='knots', walk__boundary='clamped').sample([0.0])
    assert abs(s[0, 0, 1]) < 1e-12 and abs(s[0, 0, 2]) > 1e-3


def test_method3_is_c2_and_method2_only_c1_at_the_knots():
    t = (0.0, 0.15, 0.5, 0.9, 1.05)
    m3 = ip.interpolate(t, TABLE_X, 3, 'rest')
    m2 = ip.interpolate(t, TABLE_X, 2)
    j3, j2 = _jumps(m3), _jumps(m2)
    assert j3.max() < 1e-12
    assert j2[0] < 1e-12 and j2[1] < 1e-12
    assert j2[2] > 0.1                        # method 2 really jumps in acceleration


def test_method2_velocities_follow_eq9_10():
    t = np.array([0.0, 0.15, 0.5, 0.9, 1.05])
    v = ip.heuristic_velocities(t, TABLE_Z)
    slopes = np.diff(TABLE_Z) / np.diff(t)
    assert v[0] == 0.0 and v[-1] == 0.0
    assert v[1] == pytest.approx(0.5 * (slopes[0] + slopes[1]))   # both rising
    assert v[2] == 0.0                                           # apex: sign change
    pp = ip.interpolate(t, TABLE_Z, 2)
    np.testing.assert_allclose(pp(t, 1), v, atol=1e-12)


def test_method1_uses_given_via_velocities():
    via = [0.5, 0.8, 0.4, 0.1, 0.0, -0.2, 1.0, -1.0]
    plan = _step(walk__method=1, walk__contact='knots', walk__via_velocities=via)
    s = plan.sample([0.15, 0.5, 0.9])
    np.testing.assert_allclose(s[:, 0, 1], via[0:3], atol=1e-12)
    np.testing.assert_allclose(s[:, 1, 1], via[3:6], atol=1e-12)
    np.testing.assert_allclose(s[[0, 2], 2, 1], via[6:8], atol=1e-12)


def test_c2_spline_end_conditions_and_knots():
    t = [0.0, 0.3, 1.0]
    pp = ip.c2_spline(t, [0.0, 1.0, 0.5], [(1, 0.2), (2, -1.0)], [(1, 0.0), (2, 3.0)])
    np.testing.assert_allclose(pp(t), [0.0, 1.0, 0.5], atol=1e-12)
    assert pp(0.0, 1) == pytest.approx(0.2) and pp(0.0, 2) == pytest.approx(-1.0)
    assert pp(1.0, 1) == pytest.approx(0.0, abs=1e-12) and pp(1.0, 2) == pytest.approx(3.0)
    assert np.isnan(pp(1.5))                  # never extrapolates


def _sole(plan, t):
    s = plan.sample(t)
    g = foot_geometry(plan.params)
    toe = g.toe(s[:, 0, 0], s[:, 1, 0], s[:, 2, 0])
    heel = g.heel(s[:, 0, 0], s[:, 1, 0], s[:, 2, 0])
    return toe, heel


@pytest.mark.parametrize('method', [1, 2, 3])
def test_pivot_contact_has_no_slip_and_no_penetration(method):
    plan = _step(walk__method=method)
    t = np.linspace(0.0, 1.05, 10501)
    toe, heel = _sole(plan, t)
    toe_off, strike = t <= 0.15, t >= 0.9
    assert np.ptp(toe[0][toe_off]) < 1e-12 and np.abs(toe[1][toe_off]).max() < 1e-12
    assert np.ptp(heel[0][strike]) < 1e-12 and np.abs(heel[1][strike]).max() < 1e-12
    assert min(toe[1].min(), heel[1].min()) > -1e-12


def test_pivot_pitch_has_right_sense_at_heel_strike():
    plan = _step()
    s = plan.sample([0.9 - 1e-3, 0.9 + 1e-3])
    assert s[1, 2, 0] > s[0, 2, 0] - 1e-9     # rotating toe-down at heel strike
    assert plan.sample(np.linspace(0, 1.05, 2001))[:, 2, 0].min() >= -0.5 - 1e-9


def test_knots_contact_reports_paper_slip_and_sink():
    plan = _step(walk__method=2, walk__contact='knots')
    t = np.linspace(0.0, 1.05, 10501)
    toe, heel = _sole(plan, t)
    slip = np.ptp(toe[0][t <= 0.15])
    sink = -min(toe[1].min(), heel[1].min())
    assert 0.005 < slip < 0.009 and 0.003 < sink < 0.006    # SPEC 5: up to 8 mm and 5 mm


def test_periodic_hip_knots_and_periodicity():
    plan = _step()
    hip = plan.hip
    x = hip.x(0.0, 3.0, 0.0, 0.0)
    z = hip.z(0.0, 3.0, 0.0)
    np.testing.assert_allclose(x([0.0, 0.15, 0.9]), [0.11, 0.15, 0.36], atol=1e-12)
    np.testing.assert_allclose(z([0.075, 0.525, 0.975]), [0.62, 0.63, 0.62], atol=1e-12)
    t = np.linspace(0.0, 2.0, 301)
    for n in range(3):
        np.testing.assert_allclose(x(t + 0.9, n) - x(t, n), [0.25, 0, 0][n], atol=1e-9)
        np.testing.assert_allclose(z(t + 0.9, n), z(t, n), atol=1e-9)
    assert abs(z(0.525, 1)) < 1e-9           # H_hmax in the middle of single support


def _heel_before_strike(landing_height_m, taus_s):
    """Return the heel's height and its x from the strike x, ``taus_s`` before a heel strike."""
    from biped_gait_planner.core.planner import plan_walk
    params = GaitParams().with_overrides({'walk.lateral': False,
                                          'swing.landing_height_m': landing_height_m})
    plan = plan_walk(params)
    g, s, foot = foot_geometry(params), 2, plan.swing_feet[2]
    strike_s = plan.swing_start_s[s] + params.timing.step_period_s
    pos = plan.positions(strike_s - np.append(taus_s, 0.0))[:, 3 * foot:3 * foot + 3]
    heel_x, heel_z = g.heel(pos[:, 0], pos[:, 1], pos[:, 2])
    return plan, strike_s, pos, heel_z[:-1], heel_x[:-1] - heel_x[-1]


def test_the_swing_comes_down_onto_its_heel_not_along_the_ground():
    taus = np.array([0.02, 0.04, 0.06, 0.08])
    # The paper's swing skims: 80 ms before heel strike its heel is half a millimetre up and
    # still 3 mm behind, so a leg sagging 2 mm under its load lands 0.1 s early, sliding.
    *_, paper_z, paper_x = _heel_before_strike(0.0, taus)
    assert paper_z.max() < 0.001 and paper_x.min() < -0.002
    plan, strike_s, pos, heel_z, heel_x = _heel_before_strike(0.02, taus)
    landing = plan.params.swing
    # the ankle passes landing_height_m right above its heel-strike pose, landing_time_s before
    np.testing.assert_allclose(pos[-2, :2], pos[-1, :2] + [0.0, landing.landing_height_m],
                               atol=1e-12)
    assert taus[-1] == landing.landing_time_s
    assert heel_z[1] > 0.003 and heel_z[2] > 0.01      # 40 and 60 ms before: well above
    assert np.abs(heel_x).max() < 0.001                 # coming down, not along


def test_landing_rules_name_the_parameter():
    with pytest.raises(ParameterError, match=r'swing.landing_time_s = 0.4: must lie in \(0, '
                                             r'timing.step_period_s - timing.apex_time_s\)'):
        GaitParams().with_overrides({'swing.landing_time_s': 0.4})
    with pytest.raises(ParameterError, match=r'swing.landing_height_m = 0.03: must be < '
                                             r'swing.apex_height_m'):
        GaitParams().with_overrides({'swing.landing_height_m': 0.03,
                                     'swing.apex_height_m': 0.12})
    assert GaitParams().with_overrides({'swing.landing_height_m': 0.0,
                                        'swing.landing_time_s': 5.0}).swing.landing_time_s == 5.0
