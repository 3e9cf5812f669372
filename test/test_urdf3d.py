"""The 3D URDF (issue 15): the sagittal robot's bodies with hip and ankle roll, wide soles."""

from pathlib import Path

from biped_gait_planner.core.params import GaitParams
import numpy as np
import pytest
import yourdfpy

ROOT = Path(__file__).resolve().parents[1] / 'urdf'
SIDES = ('left', 'right')
KINDS = ('hip_roll', 'hip_pitch', 'knee_pitch', 'ankle_pitch', 'ankle_roll')
#: Each joint's parent and child link (without the side) and its axis.
CHAIN = {'hip_roll': ('pelvis', 'hip', (1.0, 0.0, 0.0)),
         'hip_pitch': ('hip', 'thigh', (0.0, 1.0, 0.0)),
         'knee_pitch': ('thigh', 'shank', (0.0, 1.0, 0.0)),
         'ankle_pitch': ('shank', 'ankle', (0.0, 1.0, 0.0)),
         'ankle_roll': ('ankle', 'foot', (1.0, 0.0, 0.0))}


def _load(name):
    model = yourdfpy.URDF.load(str(ROOT / name), build_scene_graph=True, load_meshes=False,
                               build_collision_scene_graph=False)
    assert model.validate()
    return model


@pytest.fixture(scope='module')
def robot():
    """Return the parsed 3D URDF."""
    return _load('biped.urdf')


@pytest.fixture(scope='module')
def sagittal():
    """Return the parsed sagittal URDF (the bodies the 3D one must share)."""
    return _load('biped_sagittal.urdf')


def test_ten_joints_in_chain_order_with_their_axes(robot):
    assert robot.robot.name == 'biped'
    assert robot.base_link == 'pelvis'
    names = [f'{side}_{kind}' for side in SIDES for kind in KINDS]
    assert sorted(robot.actuated_joint_names) == sorted(names)
    joints = {j.name: j for j in robot.robot.joints}
    for side in SIDES:
        for kind in KINDS:
            joint = joints[f'{side}_{kind}']
            parent, child, axis = CHAIN[kind]
            assert joint.type == 'revolute'
            assert joint.parent == (parent if parent == 'pelvis' else f'{side}_{parent}')
            assert joint.child == f'{side}_{child}'
            np.testing.assert_array_equal(joint.axis, axis)
            np.testing.assert_array_equal(joint.origin[:3, :3], np.eye(3))  # no rpy
            assert joint.limit.lower <= 0.0 <= joint.limit.upper
            assert joint.limit.lower < joint.limit.upper
            assert joint.limit.effort > 0.0 and joint.limit.velocity > 0.0
        assert joints[f'{side}_knee_pitch'].limit.lower == 0.0  # the knee bends forward only
        for kind in ('hip_roll', 'ankle_roll'):
            limit = joints[f'{side}_{kind}'].limit
            assert (limit.lower, limit.upper) == (-0.5, 0.5)


def test_same_masses_centres_and_inertias_as_the_sagittal_urdf(robot, sagittal):
    limits = {j.name: j.limit for j in robot.robot.joints if j.type == 'revolute'}
    for joint in sagittal.robot.joints:
        if joint.type == 'revolute':  # the pitch joints keep their limits
            assert limits[joint.name] == joint.limit, joint.name
    mass = {link.name: link.inertial for link in robot.robot.links if link.inertial}
    flat = {link.name: link.inertial for link in sagittal.robot.links if link.inertial}
    assert set(mass) == set(flat)  # the roll housings carry no mass
    for name, inertial in flat.items():
        assert mass[name].mass == inertial.mass, name
        np.testing.assert_array_equal(mass[name].inertia, inertial.inertia, err_msg=name)
        np.testing.assert_array_equal(mass[name].origin, inertial.origin, err_msg=name)
    total = sum(i.mass for i in mass.values())
    assert total == sum(i.mass for i in flat.values()) == pytest.approx(18.0)


def test_lengths_hip_width_and_soles_are_the_parameters(robot, sagittal):
    params = GaitParams()
    leg, foot = params.leg, params.foot
    robot.update_cfg({})
    sagittal.update_cfg({})
    for side, sign in zip(SIDES, (1.0, -1.0)):
        def at(link, model=robot):
            return model.get_transform(f'{side}_{link}', 'pelvis')[:3, 3]

        np.testing.assert_allclose(at('hip'), [0.0, sign * leg.hip_width_m / 2, 0.0],
                                   atol=1e-12)
        np.testing.assert_allclose(at('thigh'), at('hip'), atol=1e-12)  # roll and pitch meet
        np.testing.assert_allclose(at('thigh') - at('shank'), [0, 0, leg.thigh_length_m],
                                   atol=1e-12)
        np.testing.assert_allclose(at('shank') - at('foot'), [0, 0, leg.shank_length_m],
                                   atol=1e-12)
        np.testing.assert_allclose(at('ankle'), at('foot'), atol=1e-12)
        np.testing.assert_allclose(at('foot') - at('sole'), [0, 0, foot.ankle_height_m],
                                   atol=1e-12)
        for link in ('thigh', 'shank', 'foot', 'sole'):
            np.testing.assert_allclose(at(link), at(link, sagittal), atol=1e-12)
        for geometry in ('collisions', 'visuals'):
            box = [g for g in getattr(robot.link_map[f'{side}_foot'], geometry)
                   if g.geometry.box][0]
            size, origin = box.geometry.box.size, box.origin[:3, 3]
            assert origin[0] - size[0] / 2 == pytest.approx(-foot.heel_length_m)
            assert origin[0] + size[0] / 2 == pytest.approx(foot.toe_length_m)
            assert origin[1] == 0.0 and size[1] == pytest.approx(foot.width_m)
            assert origin[2] - size[2] / 2 == pytest.approx(-foot.ankle_height_m)


def test_roll_joints_turn_about_x_at_the_hip_and_the_ankle(robot):
    robot.update_cfg({'left_hip_roll': 0.2})
    hip = robot.get_transform('left_hip', 'pelvis')
    ankle = robot.get_transform('left_foot', 'pelvis')[:3, 3]
    # the leg swings outward (+y for the left leg) by 0.6 sin 0.2 and up by 0.6 (1 - cos 0.2)
    np.testing.assert_allclose(ankle - hip[:3, 3], [0.0, 0.6 * np.sin(0.2), -0.6 * np.cos(0.2)],
                               atol=1e-12)
    robot.update_cfg({'left_hip_roll': 0.2, 'left_ankle_roll': -0.2})
    np.testing.assert_allclose(robot.get_transform('left_foot', 'pelvis')[:3, :3], np.eye(3),
                               atol=1e-12)  # the sole is flat again
