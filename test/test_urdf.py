"""The URDF models the robot of SPEC 9: same joints, dimensions and forward kinematics."""

from pathlib import Path

from biped_gait_planner.core.legs import JOINT_NAMES, leg_fk
from biped_gait_planner.core.params import GaitParams
from biped_gait_planner.core.planner import plan_walk
from biped_gait_planner.core.walk import CARTESIAN_CHANNELS
import numpy as np
import pytest
import yourdfpy

#: These tests are of the sagittal walk (walk.lateral false) and its planar robot.
SAGITTAL = GaitParams().with_overrides({'walk.lateral': False})

URDF_PATH = Path(__file__).resolve().parents[1] / 'urdf' / 'biped_sagittal.urdf'
SIDES = ('left', 'right')


@pytest.fixture(scope='module')
def robot():
    """Return the parsed URDF with its scene graph."""
    model = yourdfpy.URDF.load(str(URDF_PATH), build_scene_graph=True, load_meshes=False,
                               build_collision_scene_graph=False)
    assert model.validate()
    return model


@pytest.fixture(scope='module')
def defaults():
    """Return the default parameters (the leg dimensions the URDF must match)."""
    return SAGITTAL


def _pitch_of(rotation):
    """Return the pitch of a rotation about +y, asserting it is one."""
    np.testing.assert_allclose(rotation[1], [0.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(rotation[:, 1], [0.0, 1.0, 0.0], atol=1e-12)
    # R_y(p) = [[cos p, 0, sin p], [0, 1, 0], [-sin p, 0, cos p]]
    return np.arctan2(rotation[0, 2], rotation[0, 0])


def _urdf_fk(model, cfg, side):
    """Return knee (x, z), ankle (x, z), foot pitch and the ankle y of one leg."""
    model.update_cfg(cfg)
    knee = model.get_transform(f'{side}_shank', 'pelvis')
    foot = model.get_transform(f'{side}_foot', 'pelvis')
    return (knee[0, 3], knee[2, 3]), (foot[0, 3], foot[2, 3]), _pitch_of(foot[:3, :3]), foot[1, 3]


def test_joints_links_and_axes(robot):
    assert robot.robot.name == 'biped_sagittal'
    assert robot.base_link == 'pelvis'
    assert tuple(robot.actuated_joint_names) == JOINT_NAMES
    links = {link.name for link in robot.robot.links}
    for side in SIDES:
        assert {f'{side}_thigh', f'{side}_shank', f'{side}_foot', f'{side}_sole'} <= links
    chain = {'hip_pitch': ('pelvis', 'thigh'), 'knee_pitch': ('thigh', 'shank'),
             'ankle_pitch': ('shank', 'foot')}
    for joint in robot.robot.joints:
        if joint.type == 'fixed':
            continue
        assert joint.type == 'revolute', joint.name
        np.testing.assert_array_equal(joint.axis, [0.0, 1.0, 0.0])
        side, kind = joint.name.split('_', 1)
        parent, child = chain[kind]
        assert joint.parent == (parent if parent == 'pelvis' else f'{side}_{parent}')
        assert joint.child == f'{side}_{child}'
        assert joint.limit.lower < joint.limit.upper
        if kind == 'knee_pitch':
            assert joint.limit.lower == 0.0  # the knee bends forward only
    for link in robot.robot.links:
        if link.name.endswith('_sole'):
            continue
        assert link.inertial is not None and link.inertial.mass > 0.0, link.name
        assert link.visuals, link.name


def test_dimensions_are_the_default_parameters(robot, defaults):
    robot.update_cfg(dict.fromkeys(JOINT_NAMES, 0.0))
    leg, foot = defaults.leg, defaults.foot
    for side, sign in zip(SIDES, (1.0, -1.0)):
        hip = robot.get_transform(f'{side}_thigh', 'pelvis')[:3, 3]
        knee = robot.get_transform(f'{side}_shank', 'pelvis')[:3, 3]
        ankle = robot.get_transform(f'{side}_foot', 'pelvis')[:3, 3]
        sole = robot.get_transform(f'{side}_sole', 'pelvis')[:3, 3]
        np.testing.assert_allclose(hip, [0.0, sign * leg.hip_width_m / 2, 0.0], atol=1e-12)
        np.testing.assert_allclose(hip - knee, [0.0, 0.0, leg.thigh_length_m], atol=1e-12)
        np.testing.assert_allclose(knee - ankle, [0.0, 0.0, leg.shank_length_m], atol=1e-12)
        np.testing.assert_allclose(ankle - sole, [0.0, 0.0, foot.ankle_height_m], atol=1e-12)
        # The sole box reaches from the heel to the toe and its bottom is the sole.
        sole_box = [v for v in robot.link_map[f'{side}_foot'].visuals if v.geometry.box][0]
        size, origin = sole_box.geometry.box.size, sole_box.origin[:3, 3]
        assert origin[0] - size[0] / 2 == pytest.approx(-foot.heel_length_m)
        assert origin[0] + size[0] / 2 == pytest.approx(foot.toe_length_m)
        assert origin[2] - size[2] / 2 == pytest.approx(-foot.ankle_height_m)


def test_fk_equals_core_fk_for_joint_angle_sets(robot, defaults):
    rng = np.random.default_rng(20240611)
    angles = np.vstack([np.zeros(3), [0.4, 0.8, -0.3], [-0.5, 1.2, 0.6],
                        rng.uniform([-1.0, 0.0, -1.0], [1.0, 2.0, 1.0], size=(20, 3))])
    thigh, shank = defaults.leg.thigh_length_m, defaults.leg.shank_length_m
    for side in SIDES:
        for hip_q, knee_q, ankle_q in angles:
            cfg = {f'{side}_hip_pitch': hip_q, f'{side}_knee_pitch': knee_q,
                   f'{side}_ankle_pitch': ankle_q}
            knee, ankle, pitch, _ = _urdf_fk(robot, cfg, side)
            core_knee, core_ankle, core_pitch = leg_fk(hip_q, knee_q, ankle_q, 0.0, 0.0,
                                                       thigh, shank)
            np.testing.assert_allclose(knee, core_knee, atol=1e-12)
            np.testing.assert_allclose(ankle, core_ankle, atol=1e-12)
            assert pitch == pytest.approx(float(core_pitch), abs=1e-12)


def test_fk_of_a_planned_walk_is_the_planned_ankle_pose(robot, defaults):
    plan = plan_walk(defaults)
    t = np.linspace(0.0, plan.duration_s, 97)
    samples = plan.sample(t)
    col = {name: i for i, name in enumerate(CARTESIAN_CHANNELS)}
    pos = samples.position
    thigh, shank = plan.params.leg.thigh_length_m, plan.params.leg.shank_length_m
    limits = {j.name: (j.limit.lower, j.limit.upper) for j in robot.robot.joints
              if j.type == 'revolute'}
    worst = 0.0
    for k in range(len(t)):
        q = dict(zip(JOINT_NAMES, samples.joint_position[k]))
        for name, value in q.items():
            lower, upper = limits[name]
            assert lower <= value <= upper, (name, value, t[k])
        hip_x, hip_z, trunk = pos[k, col['hip_x']], pos[k, col['hip_z']], pos[k, col['hip_pitch']]
        c, s = np.cos(trunk), np.sin(trunk)
        for side in SIDES:
            _, (ax, az), pitch, _ = _urdf_fk(robot, q, side)
            # The pelvis stands at the planned hip pose in the walk frame.
            world = (hip_x + c * ax + s * az, hip_z - s * ax + c * az, trunk + pitch)
            planned = (pos[k, col[f'{side}_ankle_x']], pos[k, col[f'{side}_ankle_z']],
                       pos[k, col[f'{side}_foot_pitch']])
            np.testing.assert_allclose(world, planned, atol=1e-9, err_msg=f'{side} t={t[k]}')
            core = leg_fk(q[f'{side}_hip_pitch'], q[f'{side}_knee_pitch'],
                          q[f'{side}_ankle_pitch'], 0.0, 0.0, thigh, shank)
            worst = max(worst, abs(core[1][0] - ax), abs(core[1][1] - az))
    assert worst < 1e-12
