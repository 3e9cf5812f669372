"""
The ~/trajectory points reproduce the planned joint angles under ros2_control interpolation.

joint_trajectory_controller interpolates positions and velocities with cubic Hermite
polynomials and, given accelerations, with quintics. Both are rebuilt here independently
with scipy (CubicHermiteSpline; BPoly.from_derivatives) from the points and compared with
``plan.sample(t).joint_position`` every millisecond of whole planned walks.
"""

from biped_gait_planner.core.errors import ParameterError
from biped_gait_planner.core.handoff import trajectory_points
from biped_gait_planner.core.legs import JOINT_NAMES
from biped_gait_planner.core.legs3d import JOINT_NAMES_3D
from biped_gait_planner.core.params import GaitParams, PAPER_SCHEDULE
from biped_gait_planner.core.planner import plan_walk
import numpy as np
import pytest
from scipy.interpolate import BPoly, CubicHermiteSpline

CUBIC_BOUND_RAD = 1e-3
QUINTIC_BOUND_RAD = 1e-4
CASES = {
    'method3_rest': {},
    'method2': {'walk.method': 2},
    'method1': {'walk.method': 1},
    # The paper's knots contact keeps the paper's schedule (with the overlap its pitch
    # overshoots past the ankle's limits in the last swing)
    'method3_knots_contact': {'walk.contact': 'knots', **PAPER_SCHEDULE},
    'method3_long_steps': {'walk.num_steps': 10, 'step.length_m': 0.3, 'swing.apex_x_m': 0.28},
    'lateral_3d': {'walk.lateral': True},   # twelve joints: hip yaw, hip and ankle roll too
}


def _grid_1khz(duration_s, offset_s=0.0):
    n = int(np.floor((duration_s - offset_s) * 1000.0 + 1e-9)) + 1
    t = offset_s + np.arange(n) / 1000.0
    return t if duration_s - t[-1] < 1e-9 else np.append(t, duration_s)


def _errors(points, plan, t):
    q = plan.sample(t).joint_position
    cubic = CubicHermiteSpline(points.times_s, points.positions, points.velocities)(t)
    quintic = np.column_stack([
        BPoly.from_derivatives(points.times_s,
                               np.stack([points.positions[:, j], points.velocities[:, j],
                                         points.accelerations[:, j]], axis=1),
                               orders=5)(t)
        for j in range(q.shape[1])])
    return np.abs(cubic - q).max(), np.abs(quintic - q).max()


@pytest.fixture(scope='module', params=sorted(CASES))
def planned(request):
    """Return (case name, plan, trajectory points) for one walk."""
    # The sagittal cases stay sagittal whatever walk.lateral's default; lateral_3d is 3D.
    plan = plan_walk(GaitParams().with_overrides(dict({'walk.lateral': False},
                                                      **CASES[request.param])))
    return request.param, plan, trajectory_points(plan)


def test_cubic_and_quintic_reproduce_the_plan_at_1khz(planned, record_property):
    name, plan, points = planned
    t = _grid_1khz(plan.duration_s)
    cubic, quintic = _errors(points, plan, t)
    record_property('points', len(points))
    record_property('cubic_error_rad', float(cubic))
    record_property('quintic_error_rad', float(quintic))
    # shown with pytest -rP (the suite runs in pytest-xdist workers: no direct output)
    print(f'[handoff] {name}: {len(points)} points for {plan.duration_s:.2f} s '
          f'({len(t)} samples at 1 kHz), cubic {cubic:.2e} rad, quintic {quintic:.2e} rad')
    assert cubic <= CUBIC_BOUND_RAD
    assert quintic <= QUINTIC_BOUND_RAD
    # The reported errors are the ones measured here.
    assert points.cubic_error_rad == pytest.approx(cubic, rel=1e-6, abs=1e-12)
    assert points.quintic_error_rad == pytest.approx(quintic, rel=1e-6, abs=1e-12)
    # A hand-off, not a dump of the 1 kHz grid.
    assert len(points) < len(t) / 10


def test_bounds_hold_between_the_grid_samples(planned):
    _, plan, points = planned
    cubic, quintic = _errors(points, plan, _grid_1khz(plan.duration_s, offset_s=0.0005))
    assert cubic <= CUBIC_BOUND_RAD
    assert quintic <= QUINTIC_BOUND_RAD


def test_points_are_samples_of_the_plan(planned):
    _, plan, points = planned
    t = points.times_s
    assert t[0] == 0.0 and t[-1] == pytest.approx(plan.duration_s, abs=1e-12)
    assert np.all(np.diff(t) > 0.0)
    s = plan.sample(t)
    np.testing.assert_array_equal(points.positions, s.joint_position)
    np.testing.assert_array_equal(points.velocities, s.joint_velocity)
    np.testing.assert_array_equal(points.accelerations, s.joint_acceleration)
    names = JOINT_NAMES_3D if plan.params.walk.lateral else JOINT_NAMES
    assert points.joint_names == names == plan.joint_names
    assert points.positions.shape == (len(t), len(names))
    assert not points.positions.flags.writeable


def test_a_uniform_grid_of_as_many_points_fails_the_bounds(planned):
    # The refinement matters: the same number of evenly spaced points does worse.
    _, plan, points = planned
    t_uniform = np.linspace(0.0, plan.duration_s, len(points))
    s = plan.sample(t_uniform)

    class Uniform:
        times_s, positions = t_uniform, s.joint_position
        velocities, accelerations = s.joint_velocity, s.joint_acceleration

    cubic, quintic = _errors(Uniform, plan, _grid_1khz(plan.duration_s))
    assert cubic > CUBIC_BOUND_RAD or quintic > QUINTIC_BOUND_RAD


def test_cubic_only_mode_and_tighter_tolerance():
    plan = plan_walk(GaitParams().with_overrides({'walk.num_steps': 2}))
    t = _grid_1khz(plan.duration_s)
    cubic_only = trajectory_points(plan, tolerance_rad=2e-4, quintic=False)
    assert _errors(cubic_only, plan, t)[0] <= 2e-4
    tight = trajectory_points(plan, tolerance_rad=1e-5)
    assert _errors(tight, plan, t)[1] <= 1e-5
    assert len(tight) > len(trajectory_points(plan))


@pytest.mark.parametrize('name, value', [('tolerance_rad', 0.0), ('tolerance_rad', float('nan')),
                                         ('check_rate_hz', -1.0), ('first_spacing_s', 'x')])
def test_bad_arguments_name_themselves(name, value):
    plan = plan_walk(GaitParams().with_overrides({'walk.num_steps': 1}))
    with pytest.raises(ParameterError, match=name):
        trajectory_points(plan, **{name: value})
