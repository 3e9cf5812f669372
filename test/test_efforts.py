"""
Feedforward efforts (SPEC 16): the joints' torques of the planned motion, and the feet's loads.

The core's inverse dynamics (core/efforts.py over core/body3d.py) is checked against MuJoCo's:
``mj_inverse`` of the planned motion with the constraints off, less ``J^T`` of each foot's
ground wrench at its CoP. The ground reaction's split between the feet must put each CoP
inside its own sole, add up to the total and change continuously in time.
"""

import functools

from biped_gait_planner.core.body import shipped_body
from biped_gait_planner.core.body3d import robot_wrench
from biped_gait_planner.core.dynamics import multibody_wrench
from biped_gait_planner.core.efforts import foot_loads, motion_of, plan_robot
from biped_gait_planner.core.jet import Jet
from biped_gait_planner.core.lateral import polygon_outside
from biped_gait_planner.core.params import GaitParams
from biped_gait_planner.core.planner import plan_walk
from biped_gait_planner.core.stability import contact_points, support
from biped_gait_planner.core.walk import leg_states
from biped_gait_planner.sim.inverse import (efforts_of_motion, INVERSE_DISABLE_FLAGS,
                                            inverse_model_3d, planned_state, planned_state_3d)
from biped_gait_planner.sim.model import Robot, robot_spec
import numpy as np
import pytest

CASES = {
    '3d': {'walk.num_steps': 3},
    'sagittal': {'walk.lateral': False, 'walk.num_steps': 3},
    'sagittal_overlap': {'walk.lateral': False, 'walk.num_steps': 3,
                         'timing.contact_overlap_s': 0.03},
    'sagittal_stairs': {'walk.lateral': False, 'terrain.type': 'stairs',
                        'terrain.stair_height_m': 0.04, 'terrain.num_stairs': 2},
}


@functools.lru_cache(maxsize=None)
def _plan(case):
    return plan_walk(GaitParams().with_overrides(CASES[case]))


def _loads(plan, samples):
    """Return the samples' :class:`FootLoads`, their contact points and total wrench."""
    robot = plan_robot(plan)
    jets = {name: Jet(samples.joint_position[:, j], samples.joint_velocity[:, j],
                      samples.joint_acceleration[:, j]) for j, name in enumerate(plan.joint_names)}
    wrench = robot_wrench(robot, motion_of(robot, plan.channels, samples.position,
                                           samples.velocity, samples.acceleration, jets))
    points = contact_points(plan, samples.t_s, samples.position)
    return foot_loads(plan, samples.t_s, samples.position, points, wrench.force_n,
                      wrench.moment_nm), points, wrench


def _sagittal_inverse_model():
    """Return the planar robot for mj_inverse with the core's gravity (its own copy)."""
    model = robot_spec().compile()
    model.opt.disableflags |= INVERSE_DISABLE_FLAGS
    model.opt.gravity[:] = (0.0, 0.0, -9.80665)
    return Robot.of(model)


@pytest.mark.parametrize('case', ['3d', 'sagittal', 'sagittal_stairs'])
def test_efforts_equal_mujoco_inverse_dynamics(case):
    """Core efforts = mj_inverse's joint forces less J^T of the feet's wrenches (1e-6 rel)."""
    plan = _plan(case)
    s = plan.sample(plan.grid(100.0))
    loads = _loads(plan, s)[0]
    if plan.lateral is None:
        robot = _sagittal_inverse_model()
        model, state = robot.model, planned_state(robot, s)
    else:
        model = inverse_model_3d()
        state = planned_state_3d(model, plan, s)
    expected = efforts_of_motion(model, *state, plan.joint_names, loads)
    scale = np.abs(expected).max()
    assert scale > 5.0   # the legs carry the weight: torques of several N m
    assert np.abs(s.joint_effort - expected).max() <= 1e-6 * scale
    # Without the ground's share the torques would be far off: the split matters.
    assert np.abs(s.joint_effort - efforts_of_motion(
        model, *state, plan.joint_names, type(loads)(
            loads.share, loads.cop_m, 0.0 * loads.force_n, 0.0 * loads.moment_nm))).max() > 1.0


@pytest.mark.parametrize('case', sorted(CASES))
def test_feet_share_the_reaction_inside_their_soles(case):
    """Each CoP inside its own sole where the ZMP is inside the support; the sum is the total."""
    plan = _plan(case)
    s = plan.sample(plan.grid(1000.0))
    loads, points, wrench = _loads(plan, s)
    np.testing.assert_allclose(loads.force_n.sum(axis=1), wrench.force_n, rtol=0, atol=1e-9)
    np.testing.assert_allclose(loads.moment_nm.sum(axis=1), wrench.moment_nm, rtol=0,
                               atol=1e-9)
    if plan.lateral is None:
        inside = support(points).distance(s.zmp_x_m) >= 0.0
    else:
        inside = polygon_outside(plan, points, s.position, s.zmp_x_m, s.zmp_y_m) <= 0.0
    assert inside.mean() > 0.5
    half = 0.5 * plan.params.foot.width_m
    for foot, side in enumerate(('left', 'right')):
        lo_x, lo_z, hi_x, hi_z = points[foot]
        down = ~np.isnan(lo_x)
        assert np.all(loads.share[~down, foot] == 0.0)
        assert np.all((loads.share[:, foot] >= 0.0) & (loads.share[:, foot] <= 1.0))
        rows = down & inside
        cop = loads.cop_m[rows, foot]
        assert np.all(cop[:, 0] >= np.minimum(lo_x, hi_x)[rows] - 1e-9)
        assert np.all(cop[:, 0] <= np.maximum(lo_x, hi_x)[rows] + 1e-9)
        assert np.all(cop[:, 2] >= np.minimum(lo_z, hi_z)[rows] - 1e-9)
        assert np.all(cop[:, 2] <= np.maximum(lo_z, hi_z)[rows] + 1e-9)
        if plan.lateral is not None:
            y = s.position[rows, plan.channels.index(f'{side}_ankle_y')]
            assert np.all(np.abs(cop[:, 1] - y) <= half + 1e-9)
    single = np.isnan(points[0][0]) ^ np.isnan(points[1][0])
    assert np.all(loads.share[single].max(axis=1) == 1.0)   # the stance foot takes it all


@pytest.mark.parametrize('case', sorted(CASES))
def test_shares_are_continuous(case):
    """Halving the sampling interval halves the largest change of a share: no jumps."""
    plan = _plan(case)
    changes = []
    for rate in (1000.0, 2000.0, 4000.0):
        s = plan.sample(plan.grid(rate))
        loads = _loads(plan, s)[0]
        changes.append(np.abs(np.diff(loads.share[:, 0])).max())
    assert changes[0] < 0.06
    assert changes[2] < 0.3 * changes[0]


def test_standing_efforts_hold_the_weight_statically():
    """At rest both legs are loaded alike; the sagittal tree's reaction is the planar model's."""
    plan = _plan('sagittal')
    s = plan.sample(np.array([plan.duration_s, plan.duration_s + 1.0]))
    left, right = s.joint_effort[:, :3], s.joint_effort[:, 3:]
    np.testing.assert_allclose(left, right, atol=1e-9)
    wrench = _loads(plan, s)[2]
    states = leg_states(plan.params, s.position, s.velocity, s.acceleration)
    hip = ((s.position[:, 6], s.position[:, 7]), (s.acceleration[:, 6], s.acceleration[:, 7]))
    planar = multibody_wrench(shipped_body(), hip, (s.position[:, 8], 0.0, s.acceleration[:, 8]),
                              states)
    np.testing.assert_allclose(wrench.force_n[:, 2], planar.force_z_n, rtol=1e-12)
    np.testing.assert_allclose(wrench.moment_nm[:, 1], planar.moment_y_nm, rtol=1e-12,
                               atol=1e-9)


def test_trajectory_points_carry_the_sampled_efforts():
    """``~/trajectory`` points have each joint's effort at their time."""
    from biped_gait_planner.core.handoff import trajectory_points
    plan = _plan('3d')
    points = trajectory_points(plan)
    assert points.efforts.shape == points.positions.shape
    np.testing.assert_array_equal(points.efforts, plan.sample(points.times_s).joint_effort)
