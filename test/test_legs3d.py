"""
The six-joint legs' inverse kinematics (SPEC 16: hip yaw) against the URDF's forward kinematics.

Random reachable foot poses, with headings and with pitched feet on rolled legs (where the
five-joint legs turned the foot about z by atan(sin r tan theta)), are solved by
:func:`~biped_gait_planner.core.legs3d.leg_ik_3d` and moved through ``urdf/biped.urdf`` by
yourdfpy: the ankle is where it was asked, the foot's orientation is Rz(heading) Ry(pitch) and
its yaw the heading. The jets' rates and accelerations are those of finite differences.
"""

from pathlib import Path

from biped_gait_planner.core.jet import Jet
from biped_gait_planner.core.legs3d import JOINT_NAMES_3D, KINDS, leg_ik_3d, legs_3d
from biped_gait_planner.core.params import GaitParams
import numpy as np
import pytest
import yourdfpy

URDF = Path(__file__).resolve().parents[1] / 'urdf' / 'biped.urdf'
SIDES = ('left', 'right')
LEG = GaitParams().leg


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _poses(rng, n, side, headings=True):
    """Return n reachable (hip, ankle, pitch, heading) arrays: legs rolled up to 0.3 rad."""
    joint = np.array([0.0, (0.5 if side == 0 else -0.5) * LEG.hip_width_m, 0.0])
    hip = rng.uniform(-0.05, 0.05, (n, 3))
    reach = rng.uniform(0.42, 0.58, n)
    lean, roll = rng.uniform(-0.3, 0.3, n), rng.uniform(-0.3, 0.3, n)
    ankle = hip + joint + reach[:, None] * np.column_stack(
        [np.sin(lean), np.cos(lean) * np.sin(roll), -np.cos(lean) * np.cos(roll)])
    pitch = rng.uniform(-0.6, 0.6, n)
    heading = rng.uniform(-0.45, 0.45, n) if headings else np.zeros(n)
    return hip, ankle, pitch, heading


def _still(values):
    """Return a jet of ``values`` at rest."""
    return Jet.of((values, np.zeros_like(values), np.zeros_like(values)))


def _solve(side, hip, ankle, pitch, heading):
    leg = leg_ik_3d(tuple(_still(hip[:, i]) for i in range(3)),
                    tuple(_still(ankle[:, i]) for i in range(3)), _still(pitch),
                    _still(heading), side, LEG.hip_width_m, LEG.thigh_length_m,
                    LEG.shank_length_m)
    return np.column_stack([q.v for q in leg.joints()])


@pytest.fixture(scope='module')
def robot():
    """Return the 3D URDF for yourdfpy's forward kinematics."""
    return yourdfpy.URDF.load(str(URDF), build_scene_graph=True, load_meshes=False,
                              build_collision_scene_graph=False)


@pytest.mark.parametrize('headings', [True, False], ids=['headings', 'heading_0'])
@pytest.mark.parametrize('side', [0, 1], ids=SIDES)
def test_the_foot_is_where_and_as_asked_heading_and_pitch_held_exactly(robot, side, headings):
    rng = np.random.default_rng(21 + side + 2 * headings)
    hip, ankle, pitch, heading = _poses(rng, 150, side, headings)
    q = _solve(side, hip, ankle, pitch, heading)
    assert np.isfinite(q).all()
    names = [f'{SIDES[side]}_{kind}' for kind in KINDS]
    joints = {j.name: j.limit for j in robot.robot.joints}
    lower, upper = (np.array([getattr(joints[n], end) for n in names]) for end in ('lower',
                                                                                   'upper'))
    within = ((q >= lower) & (q <= upper)).all(axis=1)   # the poses the robot can take
    assert within.sum() >= 120
    hip, ankle, pitch, heading, q = (a[within] for a in (hip, ankle, pitch, heading, q))
    worst_p = worst_r = worst_yaw = 0.0
    for k in range(len(q)):
        robot.update_cfg(dict(zip(names, q[k])))
        foot = robot.get_transform(f'{SIDES[side]}_foot', 'pelvis')
        worst_p = max(worst_p, float(np.abs(hip[k] + foot[:3, 3] - ankle[k]).max()))
        wanted = _rz(heading[k]) @ _ry(pitch[k])
        worst_r = max(worst_r, float(np.abs(foot[:3, :3] - wanted).max()))
        worst_yaw = max(worst_yaw, abs(np.arctan2(foot[1, 0], foot[0, 0]) - heading[k]))
    assert worst_p < 1e-9 and worst_r < 1e-9
    assert worst_yaw < 1e-12   # the foot's yaw is its heading: it never turns on the ground
    # a pitched foot on a rolled leg: the hip yaw undoes the turn five joints left, the
    # atan(sin r tan theta) of legs3d's docstring (hip yaw = -that with heading 0)
    if not headings:
        yaw, roll = q[:, KINDS.index('hip_yaw')], q[:, KINDS.index('hip_roll')]
        theta = q[:, 2] + q[:, 3] + q[:, 4]
        np.testing.assert_allclose(yaw, -np.arctan(np.sin(roll) * np.tan(theta)), atol=1e-12)
        assert np.abs(yaw).max() > 0.1


def _motion(t):
    """Return the (hip, ankle, pitch, heading) jets of a smooth motion of the left foot."""
    def wave(mean, amplitude, rate, phase):
        arg = rate * t + phase
        return Jet.of((mean + amplitude * np.sin(arg), amplitude * rate * np.cos(arg),
                       -amplitude * rate * rate * np.sin(arg)))

    hip = (wave(0.0, 0.05, 2.0, 0.0), wave(0.0, 0.04, 3.0, 1.0), wave(0.0, 0.02, 4.0, 2.0))
    ankle = (wave(0.05, 0.15, 1.5, 0.5), wave(0.09, 0.05, 2.5, 0.0), wave(-0.5, 0.04, 3.5, 1.0))
    return hip, ankle, wave(0.1, 0.5, 2.0, 0.3), wave(0.0, 0.4, 1.7, 0.9)


def test_joint_rates_and_accelerations_are_the_derivatives_of_the_angles():
    t = np.linspace(0.0, 3.0, 301)
    h = 1e-5

    def joints(time):
        leg = leg_ik_3d(*_motion(time), 0, LEG.hip_width_m, LEG.thigh_length_m,
                        LEG.shank_length_m)
        return [np.column_stack([getattr(q, part) for q in leg.joints()])
                for part in ('v', 'd', 'dd')]

    (q, dq, ddq), before, after = joints(t), joints(t - h), joints(t + h)
    assert np.isfinite(q).all()
    np.testing.assert_allclose((after[0] - before[0]) / (2.0 * h), dq, atol=1e-7)
    np.testing.assert_allclose((after[1] - before[1]) / (2.0 * h), ddq, atol=1e-5)
    assert np.ptp(q[:, KINDS.index('hip_yaw')]) > 0.5   # the heading turns the whole leg


def test_legs_take_a_foot_yaw_channel_as_the_heading():
    t = np.linspace(0.0, 1.0, 7)
    hip, ankle, pitch, heading = _motion(t)
    channels = {'hip_x': hip[0], 'hip_y': hip[1], 'hip_z': hip[2]}
    for side, sign in zip(SIDES, (1.0, -1.0)):
        channels.update({f'{side}_ankle_x': ankle[0], f'{side}_ankle_z': ankle[2],
                         f'{side}_ankle_y': Jet.of(sign * a for a in ankle[1].triple()),
                         f'{side}_foot_pitch': pitch})
    columns = {name: i for i, name in enumerate(channels)}
    pos, vel, acc = (np.column_stack([getattr(j, part) for j in channels.values()])
                     for part in ('v', 'd', 'dd'))
    params = GaitParams()
    flat = legs_3d(params, pos, vel, acc, columns)
    expected = leg_ik_3d(hip, (ankle[0], ankle[1], ankle[2]), pitch, Jet.constant(0.0, hip[0]),
                         0, LEG.hip_width_m, LEG.thigh_length_m, LEG.shank_length_m)
    for got, want in zip(flat[0].joints(), expected.joints()):
        np.testing.assert_array_equal(got.v, want.v)
    columns['left_foot_yaw'] = pos.shape[1]
    pos, vel, acc = (np.column_stack([a, getattr(heading, part)]) for a, part in zip(
        (pos, vel, acc), ('v', 'd', 'dd')))
    turned = legs_3d(params, pos, vel, acc, columns)
    expected = leg_ik_3d(hip, ankle, pitch, heading, 0, LEG.hip_width_m, LEG.thigh_length_m,
                         LEG.shank_length_m)
    for got, want in zip(turned[0].joints(), expected.joints()):
        np.testing.assert_array_equal(got.triple(), want.triple())
    assert len(JOINT_NAMES_3D) == 2 * len(KINDS) == 12
