"""The 3D URDF (issue 15, SPEC 16): the sagittal robot's bodies with hip yaw, hip, ankle roll."""

from pathlib import Path

from biped_gait_planner.core.body3d import frames, read_urdf_3d
from biped_gait_planner.core.errors import ParameterError
from biped_gait_planner.core.jet import Jet
from biped_gait_planner.core.legs3d import JOINT_NAMES_3D
from biped_gait_planner.core.params import GaitParams
from biped_gait_planner.core.planner import plan_walk
import numpy as np
import pytest
import yourdfpy

ROOT = Path(__file__).resolve().parents[1] / 'urdf'
SIDES = ('left', 'right')
KINDS = ('hip_yaw', 'hip_roll', 'hip_pitch', 'knee_pitch', 'ankle_pitch', 'ankle_roll')
#: Each joint's parent and child link (without the side) and its axis.
CHAIN = {'hip_yaw': ('pelvis', 'hip_yaw_link', (0.0, 0.0, 1.0)),
         'hip_roll': ('hip_yaw_link', 'hip', (1.0, 0.0, 0.0)),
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


def test_twelve_joints_in_chain_order_with_their_axes(robot):
    assert robot.robot.name == 'biped'
    assert robot.base_link == 'pelvis'
    names = [f'{side}_{kind}' for side in SIDES for kind in KINDS]
    # SPEC 16: per leg hip yaw, hip roll, hip pitch, knee, ankle pitch, ankle roll; left first
    assert robot.actuated_joint_names == names == list(JOINT_NAMES_3D)
    assert len(names) == 12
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
        limit = joints[f'{side}_hip_yaw'].limit
        assert (limit.lower, limit.upper) == (-0.8, 0.8)


def test_same_masses_centres_and_inertias_as_the_sagittal_urdf(robot, sagittal):
    limits = {j.name: j.limit for j in robot.robot.joints if j.type == 'revolute'}
    for joint in sagittal.robot.joints:
        if joint.type == 'revolute':  # the pitch joints keep their limits
            assert limits[joint.name] == joint.limit, joint.name
    mass = {link.name: link.inertial for link in robot.robot.links if link.inertial}
    flat = {link.name: link.inertial for link in sagittal.robot.links if link.inertial}
    assert set(mass) == set(flat)  # the yaw and roll housings carry no mass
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
        np.testing.assert_allclose(at('hip_yaw_link'), at('hip'), atol=1e-12)  # yaw, roll
        np.testing.assert_allclose(at('thigh'), at('hip'), atol=1e-12)  # and pitch meet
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


@pytest.fixture(scope='module')
def walk3d():
    """Return the default walk in 3D."""
    return plan_walk(GaitParams().with_overrides({'walk.lateral': True}))


def test_fk_of_the_twelve_joints_is_the_planned_ankle_pose(robot, walk3d):
    t = np.linspace(0.0, walk3d.duration_s, 151)
    s = walk3d.sample(t)
    col = {name: i for i, name in enumerate(walk3d.channels)}
    limits = {j.name: (j.limit.lower, j.limit.upper) for j in robot.robot.joints
              if j.type == 'revolute'}
    worst = 0.0
    for k in range(len(t)):
        q = dict(zip(JOINT_NAMES_3D, s.joint_position[k]))
        for name, value in q.items():
            assert limits[name][0] <= value <= limits[name][1], (name, value, t[k])
        robot.update_cfg(q)
        hip = s.position[k, [col['hip_x'], col['hip_y'], col['hip_z']]]
        for side in SIDES:
            foot = robot.get_transform(f'{side}_foot', 'pelvis')
            planned = s.position[k, [col[f'{side}_ankle_{axis}'] for axis in 'xyz']]
            worst = max(worst, float(np.abs(hip + foot[:3, 3] - planned).max()))
            # the sole's lateral axis stays horizontal, its pitch is the planned one and its
            # yaw the heading (0): no foot turns on the ground, pitched or flat
            assert abs(foot[2, 1]) < 1e-12
            assert abs(foot[1, 0]) < 1e-12 and foot[0, 0] > 0.0
            pitch = -np.arcsin(foot[2, 0])
            assert pitch == pytest.approx(s.position[k, col[f'{side}_foot_pitch']], abs=1e-12)
    assert worst < 1e-9


def test_joint_rates_are_the_derivatives_of_the_angles(walk3d):
    t = np.linspace(0.05, walk3d.duration_s - 0.05, 400)
    h = 1e-6
    s, before, after = (walk3d.sample(t + dt) for dt in (0.0, -h, h))
    rate = (after.joint_position - before.joint_position) / (2.0 * h)
    acc = (after.joint_velocity - before.joint_velocity) / (2.0 * h)
    scale = 1.0 + np.abs(s.joint_velocity).max()
    assert np.abs(rate - s.joint_velocity).max() < 1e-5 * scale
    assert np.abs(acc - s.joint_acceleration).max() < 1e-3 * (1.0 + np.abs(
        s.joint_acceleration).max())
    assert np.ptp(s.joint_position[:, JOINT_NAMES_3D.index('left_hip_roll')]) > 0.1
    flat = s.position[:, walk3d.channels.index('left_foot_pitch')] == 0.0
    assert flat.sum() > 100
    # a flat foot: the ankle roll undoes the hip roll, and the hip yaw is 0
    roll, ankle_roll, yaw = (JOINT_NAMES_3D.index(f'left_{kind}') for kind in (
        'hip_roll', 'ankle_roll', 'hip_yaw'))
    np.testing.assert_allclose(s.joint_position[flat, roll], -s.joint_position[flat, ankle_roll],
                               atol=1e-12)
    np.testing.assert_allclose(s.joint_position[flat, yaw], 0.0, atol=1e-15)
    # a pitched foot on a rolled leg: the hip yaw turns the leg so that the foot does not
    assert np.abs(s.joint_position[~flat, yaw]).max() > 1e-3


def test_oblique_and_unnormalised_axes_turn_the_links_as_yourdfpy_does(tmp_path):
    # the shipped joints turn about coordinate axes (the fast path of body3d._rotate); a
    # tilted hip roll takes the Rodrigues path, and "0 2 0" must be read as the unit +y
    text = (ROOT / 'biped.urdf').read_text()
    roll = text.index('<joint name="left_hip_roll"')
    knee = text.index('<joint name="left_knee_pitch"')
    for at, axis in sorted([(roll, '0.8 0.36 0.48'), (knee, '0 2 0')], reverse=True):
        end = text.index('/>', text.index('<axis', at))
        text = text[:text.index('<axis', at)] + f'<axis xyz="{axis}"' + text[end:]
    path = tmp_path / 'oblique.urdf'
    path.write_text(text)
    tree = read_urdf_3d(path)
    axes = {j.name: j.axis for j in tree.joint_limits}
    np.testing.assert_allclose(axes['left_hip_roll'], [0.8, 0.36, 0.48], atol=1e-15)
    np.testing.assert_array_equal(axes['left_knee_pitch'], [0.0, 1.0, 0.0])
    model = yourdfpy.URDF.load(str(path), build_scene_graph=True, load_meshes=False,
                               build_collision_scene_graph=False)
    t = np.linspace(0.0, 1.0, 41)
    h = 1e-6
    names = list(axes)

    def motion(time):
        angles = {n: 0.3 * np.sin(2.0 * time + i) for i, n in enumerate(names)}
        joints = {n: Jet.of((0.3 * np.sin(2.0 * time + i), 0.6 * np.cos(2.0 * time + i),
                             -1.2 * np.sin(2.0 * time + i))) for i, n in enumerate(names)}
        base = tuple(Jet.of((c * time ** 2, 2.0 * c * time, 2.0 * c + 0 * time))
                     for c in (0.1, -0.05, 0.02))
        pitch = Jet.of((0.2 * np.sin(time), 0.2 * np.cos(time), -0.2 * np.sin(time)))
        return frames(tree, base, pitch, joints), angles

    now, angles = motion(t)
    before, after = motion(t - h)[0], motion(t + h)[0]
    for k in range(0, len(t), 10):
        model.update_cfg({n: float(q[k]) for n, q in angles.items()})
        pelvis = now['pelvis']
        for link in ('left_hip', 'left_shank', 'left_foot', 'right_foot'):
            local = model.get_transform(link, 'pelvis')
            world_r = pelvis.r[:, :, k] @ local[:3, :3]
            world_p = pelvis.p[:, k] + pelvis.r[:, :, k] @ local[:3, 3]
            np.testing.assert_allclose(now[link].r[:, :, k], world_r, atol=1e-12)
            np.testing.assert_allclose(now[link].p[:, k], world_p, atol=1e-12)
    # the recursion's rates are the derivatives of its poses: [w]x = R' R^T, v = p', a = v'
    for link in ('left_hip', 'left_shank', 'left_foot'):
        a, b, c = before[link], now[link], after[link]
        spin = np.einsum('ijn,kjn->ikn', (c.r - a.r) / (2.0 * h), b.r)
        np.testing.assert_allclose([spin[2, 1], spin[0, 2], spin[1, 0]], b.w, atol=1e-7)
        np.testing.assert_allclose((c.w - a.w) / (2.0 * h), b.dw, atol=1e-6)
        np.testing.assert_allclose((c.p - a.p) / (2.0 * h), b.v, atol=1e-7)
        np.testing.assert_allclose((c.v - a.v) / (2.0 * h), b.a, atol=1e-6)


@pytest.mark.parametrize('axis', ['0 0 0', 'nan 0 1'])
def test_a_zero_or_nan_joint_axis_is_refused_by_name(tmp_path, axis):
    text = (ROOT / 'biped.urdf').read_text()
    at = text.index('<axis', text.index('<joint name="left_hip_roll"'))
    text = text[:at] + f'<axis xyz="{axis}"' + text[text.index('/>', at):]
    path = tmp_path / 'bad.urdf'
    path.write_text(text)
    with pytest.raises(ParameterError, match='left_hip_roll has the axis'):
        read_urdf_3d(path)
