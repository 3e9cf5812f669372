"""
Turning in place: a 3D walk to a goal heading.

The feet turn in turn about the pelvis, at most ``step.max_turn_rad`` apart and never closer
than ``foot.min_gap_m`` (swing included: the soles' outlines on the ground); each foot turns
only in the air; the walk ends standing at rest at the goal, turned to its heading, keeps the
exact ZMP 15 mm inside its support polygon (MuJoCo inverse dynamics, 1 kHz) and walks
free-standing in MuJoCo. A walk that does not turn faces +x throughout.
"""

import math

from biped_gait_planner.core.errors import ParameterError
from biped_gait_planner.core.params import GaitParams
from biped_gait_planner.core.pelvis import hip_columns, pelvis_odometry
from biped_gait_planner.core.planner import plan_from_request, plan_walk
from biped_gait_planner.core.stability import contact_points
from biped_gait_planner.core.turns import (around, largest_turn_rad, sole_corners, sole_gap_m,
                                           sole_gaps_m, turn_headings)
import numpy as np
import pytest

PARAMS = GaitParams()
SOLE = (PARAMS.foot.heel_length_m, PARAMS.foot.toe_length_m, PARAMS.foot.width_m)
WIDTH = PARAMS.leg.hip_width_m
TURNS = {'half turn in place': (0.0, 0.0, math.pi), 'to the right': (0.0, 0.0, -math.pi / 2),
         'walk, then turn': (1.0, 0.5, math.pi / 2)}


def _plan(goal, params=PARAMS):
    return plan_walk(params, goal_x_m=goal[0], goal_y_m=goal[1], goal_yaw_rad=goal[2])


@pytest.fixture(scope='module', params=sorted(TURNS))
def turn(request):
    """Return the goal and the plan of each turning walk of TURNS."""
    goal = TURNS[request.param]
    return goal, _plan(goal)


def test_sole_gap_is_the_distance_between_the_outlines():
    assert sole_gap_m((0.0, 0.06, 0.0), (0.0, -0.06, 0.0), SOLE) == pytest.approx(0.04)
    assert sole_gap_m((0.0, 0.0, 0.0), (0.05, 0.0, 0.3), SOLE) == 0.0          # overlapping
    assert sole_gap_m((0.0, 0.0, 0.0), (0.26, 0.0, 0.0), SOLE) == pytest.approx(0.10)
    # A quarter turn: the toe of one 0.03 m from the side of the other.
    assert sole_gap_m((0.0, 0.0, 0.0), (0.0, 0.15, math.pi / 2), SOLE) == pytest.approx(0.03)
    corners = np.array(sole_corners((0.1, 0.2, math.pi / 2), SOLE))
    np.testing.assert_allclose(corners.min(axis=0), [0.06, 0.12], atol=1e-12)
    np.testing.assert_allclose(corners.max(axis=0), [0.14, 0.28], atol=1e-12)


def test_the_largest_turn_keeps_the_gap_and_no_larger_one_does():
    delta = largest_turn_rad(0.35, 0.02, WIDTH, SOLE)
    assert 0.2 < delta < 0.35
    for foot in (0, 1):
        for sign in (1.0, -1.0):
            turned = around((0.0, 0.0), sign * delta, foot, WIDTH)
            assert sole_gap_m(turned, around((0.0, 0.0), 0.0, 1 - foot, WIDTH), SOLE) >= \
                0.02 - 1e-9
    wider = [sole_gap_m(around((0.0, 0.0), s * (delta + 1e-3), f, WIDTH),
                        around((0.0, 0.0), 0.0, 1 - f, WIDTH), SOLE)
             for f in (0, 1) for s in (1.0, -1.0)]
    assert min(wider) < 0.02
    assert largest_turn_rad(0.35, 0.0, WIDTH, SOLE) == 0.35
    assert largest_turn_rad(0.35, 0.05, WIDTH, SOLE) == 0.0   # closer than that at rest


def test_turn_headings_share_the_turn_and_end_with_both_feet_at_the_goal():
    headings = turn_headings(0.0, math.pi, 0.25)
    assert len(headings) == math.ceil(math.pi / 0.25) + 1
    steps = np.diff([0.0] + headings)
    assert np.all(steps <= 0.25 + 1e-12) and headings[-2:] == [math.pi, math.pi]
    assert turn_headings(0.3, 0.3, 0.25) == []
    with pytest.raises(ValueError, match='delta_rad'):
        turn_headings(0.0, 1.0, 0.0)


def test_a_turning_walk_ends_standing_at_the_goal_turned_to_its_heading(turn):
    goal, plan = turn
    col = {name: i for i, name in enumerate(plan.channels)}
    end = plan.sample(np.array([plan.duration_s]))
    row = end.position[0]
    assert (row[col['hip_x']], row[col['hip_y']]) == pytest.approx(goal[:2], abs=1e-9)
    for name in ('hip_yaw', 'left_foot_yaw', 'right_foot_yaw'):
        assert row[col[name]] == pytest.approx(goal[2], abs=1e-12)
    for foot, side in enumerate(('left', 'right')):   # side by side across the heading
        x, y, _ = around(goal[:2], goal[2], foot, WIDTH)
        assert (row[col[f'{side}_ankle_x']], row[col[f'{side}_ankle_y']]) == pytest.approx(
            (x, y), abs=1e-9)
    assert np.abs(end.velocity).max() < 1e-15 and np.abs(end.acceleration).max() < 1e-12
    assert plan.min_margin_m >= 0.015 and plan.infeasibility is None


def test_the_feet_turn_only_in_the_air_and_the_soles_keep_their_gap(turn):
    _, plan = turn
    col = {name: i for i, name in enumerate(plan.channels)}
    t = plan.check_times_s()
    pos, vel, _ = plan.sample_cartesian(t)
    points = contact_points(plan, t, pos)
    delta = largest_turn_rad(PARAMS.step.max_turn_rad, PARAMS.foot.min_gap_m, WIDTH, SOLE)
    for foot, side in enumerate(('left', 'right')):
        down = ~np.isnan(points[foot][0])
        assert np.abs(vel[down, col[f'{side}_foot_yaw']]).max() < 1e-12
    feet = np.abs(pos[:, col['left_foot_yaw']] - pos[:, col['right_foot_yaw']])
    assert feet.max() <= delta + 1e-9 <= PARAMS.step.max_turn_rad + 1e-9
    # The pelvis heads between the feet; each hip yaw joint turns half their difference.
    np.testing.assert_allclose(pos[:, col['hip_yaw']], 0.5 * (pos[:, col['left_foot_yaw']] + pos[
        :, col['right_foot_yaw']]), atol=1e-12)
    poses = [np.column_stack([pos[:, col[f'{side}_ankle_x']], pos[:, col[f'{side}_ankle_y']],
                              pos[:, col[f'{side}_foot_yaw']]]) for side in ('left', 'right')]
    gaps = [sole_gap_m(tuple(a), tuple(b), SOLE) for a, b in zip(*poses)]
    assert min(gaps) >= PARAMS.foot.min_gap_m - 1e-9
    joints = plan.sample(t, efforts=False).joint_position
    for side in ('left', 'right'):   # a flat foot: its hip yaw joint turns it from the pelvis
        flat = pos[:, col[f'{side}_foot_pitch']] == 0.0
        hip_yaw = joints[flat, plan.joint_names.index(f'{side}_hip_yaw')]
        np.testing.assert_allclose(hip_yaw, (pos[:, col[f'{side}_foot_yaw']]
                                             - pos[:, col['hip_yaw']])[flat], atol=1e-9)


def test_the_headings_are_c2_across_every_event(turn):
    _, plan = turn
    jumps = plan.jumps(plan.event_times())
    assert jumps['position'] < 1e-6 and jumps['velocity'] < 1e-5
    assert jumps['acceleration'] < 1e-3 and jumps['joint_velocity'] < 1e-4


def test_a_turning_walk_replans_from_its_request_bit_for_bit():
    plan = _plan(TURNS['walk, then turn'])
    assert plan.request['goal_yaw_rad'] == math.pi / 2
    again = plan_from_request(plan.request)
    t = plan.grid(100.0)
    a, b = plan.sample(t), again.sample(t)
    for name in ('position', 'velocity', 'joint_position', 'joint_effort', 'zmp_x_m', 'zmp_y_m'):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_a_walk_that_does_not_turn_faces_x_and_keeps_its_request():
    plan = plan_walk(PARAMS, goal_x_m=1.0, goal_y_m=0.3)
    assert 'goal_yaw_rad' not in plan.request
    s = plan.sample(plan.grid(100.0))
    np.testing.assert_array_equal(s.position[:, -3:], 0.0)
    same = plan_walk(PARAMS, goal_x_m=1.0, goal_y_m=0.3, goal_yaw_rad=0.0)
    np.testing.assert_array_equal(same.sample(s.t_s).position, s.position)


def test_the_pelvis_pose_and_twist_turn_with_its_heading(turn):
    _, plan = turn
    t = plan.check_times_s()[::7]
    s = plan.sample(t, efforts=False)
    columns = hip_columns(plan.channels)
    (x, y, z, qx, qy, qz, qw), twist = pelvis_odometry(s.position.T, s.velocity.T, columns,
                                                       trig=np)
    yaw, pitch = s.position[:, columns[4]], s.position[:, columns[3]]
    np.testing.assert_allclose(2.0 * np.arctan2(qz, qw) % (2 * np.pi),
                               yaw % (2 * np.pi), atol=1e-6)   # pitch 0 in a turn
    np.testing.assert_allclose(qx ** 2 + qy ** 2 + qz ** 2 + qw ** 2, 1.0, atol=1e-12)
    # The twist is the hip velocity in the pelvis frame: turned back, it is the world's.
    vx, vy, vz = twist[:3]
    a, b = np.cos(pitch) * vx + np.sin(pitch) * vz, np.cos(pitch) * vz - np.sin(pitch) * vx
    world = (np.cos(yaw) * a - np.sin(yaw) * vy, np.sin(yaw) * a + np.cos(yaw) * vy, b)
    for i, v in zip((columns[0], columns[1], columns[2]), world):
        np.testing.assert_allclose(v, s.velocity[:, i], atol=1e-12)
    np.testing.assert_allclose(twist[5], s.velocity[:, columns[4]] * np.cos(pitch), atol=1e-12)
    np.testing.assert_array_equal(np.column_stack([x, y, z]), s.position[:, list(columns[:3])])


@pytest.mark.parametrize('overrides, name, says', [
    ({'walk.lateral': False}, 'goal_yaw_rad', 'walk.lateral is false'),
    ({'terrain.type': 'stairs'}, 'goal_yaw_rad', 'turns on level ground only'),
    ({'foot.min_gap_m': 0.05}, 'foot.min_gap_m', 'must leave the feet room to turn'),
])
def test_a_turn_the_walk_cannot_make_is_refused_naming_why(overrides, name, says):
    with pytest.raises(ParameterError, match=says) as info:
        plan_walk(PARAMS.with_overrides(overrides), goal_x_m=0.0, goal_yaw_rad=1.0)
    assert info.value.name == name


@pytest.mark.parametrize('name', ['half turn in place', 'walk, then turn'])
def test_a_turning_walk_keeps_its_exact_margin_and_walks_in_simulation(name):
    from test_side_steps import check_exact_margin_and_simulation
    report = check_exact_margin_and_simulation(_plan(TURNS[name]), f'turn: {name}')
    assert report.end_base_error_m <= 0.030 and report.max_yaw_rad <= math.radians(3.0)


def _turned_copy(heading, origin, x, y):
    c, s = math.cos(heading), math.sin(heading)
    return origin[0] + c * x - s * y, origin[1] + s * x + c * y


@pytest.mark.parametrize('heading', [math.pi / 2, -2.5])
def test_a_walk_from_a_turned_start_is_the_walk_facing_x_turned(heading):
    # The same walk (1 m ahead, 0.3 m to the left, turning by 0.5 rad), from a robot that
    # stands at (0.2, -0.4) turned by the heading: every pose turned, joints and efforts
    # and margins the same, the ZMP turned with it.
    origin = (0.2, -0.4)
    facing_x = plan_walk(PARAMS, goal_x_m=1.0, goal_y_m=0.3, goal_yaw_rad=0.5)
    gx, gy = _turned_copy(heading, origin, 1.0, 0.3)
    turned = plan_walk(PARAMS, start_x_m=origin[0], start_y_m=origin[1], start_yaw_rad=heading,
                       goal_x_m=gx, goal_y_m=gy, goal_yaw_rad=0.5 + heading)
    assert turned.num_swings == facing_x.num_swings and turned.heading_rad == heading
    assert turned.min_margin_m == pytest.approx(facing_x.min_margin_m, abs=1e-6)
    t = facing_x.grid(100.0)
    a, b = facing_x.sample(t), turned.sample(t)
    col = {name: i for i, name in enumerate(facing_x.channels)}
    for name in ('hip', 'left_ankle', 'right_ankle'):
        x, y = _turned_copy(heading, origin, a.position[:, col[f'{name}_x']],
                            a.position[:, col[f'{name}_y']])
        np.testing.assert_allclose(b.position[:, col[f'{name}_x']], x, atol=1e-9)
        np.testing.assert_allclose(b.position[:, col[f'{name}_y']], y, atol=1e-9)
    for name in ('left_foot_yaw', 'right_foot_yaw', 'hip_yaw'):
        np.testing.assert_allclose(b.position[:, col[name]], a.position[:, col[name]] + heading,
                                   atol=1e-12)
    np.testing.assert_allclose(b.joint_position, a.joint_position, atol=1e-8)
    np.testing.assert_allclose(b.joint_effort, a.joint_effort, atol=1e-6)
    zmp = _turned_copy(heading, origin, a.zmp_x_m, a.zmp_y_m)
    np.testing.assert_allclose(np.column_stack([b.zmp_x_m, b.zmp_y_m]), np.column_stack(zmp),
                               atol=1e-8)
    assert facing_x.channels == turned.channels
    end = turned.sample(np.array([turned.duration_s])).position[0]
    assert (end[col['hip_x']], end[col['hip_y']]) == pytest.approx((gx, gy), abs=1e-9)
    assert turned.goal_x_m == pytest.approx(gx, abs=1e-9)
    again = plan_from_request(turned.request)
    np.testing.assert_array_equal(again.sample(t).position, b.position)


def test_a_takeover_of_a_walk_from_a_turned_start_stays_in_its_frame():
    heading = 1.0
    walk = plan_walk(PARAMS, start_yaw_rad=heading)   # walk.num_steps ahead, along the heading
    end = walk.sample(np.array([walk.duration_s])).position[0]
    col = {name: i for i, name in enumerate(walk.channels)}
    ahead = walk.params.walk.num_steps * walk.params.step.length_m
    assert (end[col['hip_x']], end[col['hip_y']]) == pytest.approx(
        (math.cos(heading) * ahead, math.sin(heading) * ahead), abs=1e-9)
    boundary = walk.boundary_state(walk.boundary_times_s()[1])
    assert boundary.heading_rad == heading
    gx, gy = _turned_copy(heading, (0.0, 0.0), 2.0, 0.0)
    new = plan_walk(PARAMS, start=boundary, goal_x_m=gx, goal_y_m=gy, goal_yaw_rad=heading)
    t = boundary.time_s
    assert new.heading_rad == heading
    before, after = walk.sample(np.array([t])), new.sample(np.array([0.0]))
    np.testing.assert_allclose(after.position, before.position, atol=1e-9)
    np.testing.assert_allclose(after.velocity, before.velocity, atol=1e-9)
    stop = new.sample(np.array([new.duration_s])).position[0]
    assert (stop[col['hip_x']], stop[col['hip_y']]) == pytest.approx((gx, gy), abs=1e-9)
    again = plan_from_request(new.request)
    np.testing.assert_array_equal(again.sample(new.grid(50.0)).position,
                                  new.sample(new.grid(50.0)).position)


def test_a_turned_start_needs_the_goal_y_and_level_ground():
    with pytest.raises(ParameterError, match='must be given with goal_x_m') as info:
        plan_walk(PARAMS, goal_x_m=1.0, start_yaw_rad=0.5)
    assert info.value.name == 'goal_y_m'
    with pytest.raises(ParameterError, match='turns on level ground only') as info:
        plan_walk(PARAMS.with_overrides({'terrain.type': 'rough'}), start_yaw_rad=0.5)
    assert info.value.name == 'start_yaw_rad'


def test_a_takeover_in_the_middle_of_a_turn_walks_on_from_the_feet_as_they_stand():
    from biped_gait_planner.stream.goals import check_facing, RequestError
    plan = _plan(TURNS['walk, then turn'])
    turning = [s for s in range(plan.num_swings) if plan.footholds[s + 2].yaw_rad]
    before = plan.boundary_state(plan.swing_start_s[turning[0] - 2])
    check_facing(before.facing())   # both feet still face +x: the new walk takes over there
    during = plan.boundary_state(plan.swing_start_s[turning[0] + 2])
    assert during.rear.yaw_rad != during.front.yaw_rad   # turned apart
    with pytest.raises(RequestError, match='its front foot is turned by .* not yet flat'):
        check_facing(during)   # (not in the front foot's frame)
    facing = during.facing()
    check_facing(facing)
    t_b, h = during.time_s, facing.heading_rad
    x, y = (float(v) for v in plan.sample_cartesian(np.array([t_b]))[0][0][[6, 11]])
    new = plan_walk(PARAMS, start=facing, goal_x_m=x + math.cos(h), goal_y_m=y + math.sin(h),
                    goal_yaw_rad=h)
    assert new.min_margin_m >= 0.015
    a, b = plan.sample(np.array([t_b])), new.sample(np.array([0.0]))
    for name in ('position', 'velocity', 'acceleration', 'joint_position'):
        assert np.abs(getattr(a, name) - getattr(b, name)).max() < 1e-9, name
    end = new.sample_cartesian(np.array([new.duration_s]))[0][0]
    assert (end[6], end[11]) == pytest.approx((x + math.cos(h), y + math.sin(h)), abs=1e-9)


def test_a_turn_to_the_right_is_the_mirror_of_one_to_the_left():
    # In place from rest the foot on the side of the turn leads: no swing before the turn.
    left, right = (plan_walk(PARAMS, goal_x_m=0.0, goal_yaw_rad=sign * 2.0) for sign in (1, -1))
    delta = largest_turn_rad(PARAMS.step.max_turn_rad, PARAMS.foot.min_gap_m, WIDTH, SOLE)
    assert left.num_swings == right.num_swings == math.ceil(2.0 / delta) + 1
    assert left.swing_feet[0] == 0 and right.swing_feet[0] == 1
    t = left.grid(100.0)
    a, b = left.sample(t), right.sample(t)
    col = {name: i for i, name in enumerate(left.channels)}
    for name, sign in (('hip_x', 1), ('hip_y', -1), ('hip_yaw', -1)):
        np.testing.assert_allclose(b.position[:, col[name]], sign * a.position[:, col[name]],
                                   atol=1e-9)
    for one, other in (('left', 'right'), ('right', 'left')):
        for axis, sign in (('ankle_x', 1), ('ankle_y', -1), ('foot_yaw', -1)):
            np.testing.assert_allclose(b.position[:, col[f'{other}_{axis}']],
                                       sign * a.position[:, col[f'{one}_{axis}']], atol=1e-9)
    assert right.min_margin_m == pytest.approx(left.min_margin_m, abs=1e-9)


def test_a_boundary_state_keeps_the_headings_and_the_frame_through_its_mapping():
    plan = plan_walk(PARAMS, goal_x_m=0.0, goal_y_m=0.0, goal_yaw_rad=1.0, start_yaw_rad=0.5)
    state = plan.boundary_state(plan.swing_start_s[3])
    assert state.heading_rad == 0.5 and state.rear.yaw_rad and state.front.yaw_rad
    back = type(state).from_mapping(state.to_mapping())
    assert (back.rear, back.front, back.heading_rad) == (state.rear, state.front, 0.5)
    straight = plan_walk(PARAMS).boundary_state(2.0)   # facing +x: no yaw written
    assert len(straight.to_mapping()['rear']) == 4 and 'heading_rad' not in straight.to_mapping()


def test_the_gaps_of_many_poses_at_once_are_those_of_each_pair():
    rng = np.random.default_rng(5)
    poses = np.column_stack([rng.uniform(-0.3, 0.3, 400), rng.uniform(-0.2, 0.2, 400),
                             rng.uniform(-math.pi, math.pi, 400)])
    other = (0.02, -0.03, 0.4)
    many = sole_gaps_m(poses, other, SOLE)
    each = [sole_gap_m(tuple(p), other, SOLE) for p in poses]
    np.testing.assert_allclose(many, each, atol=1e-12)
    assert 0 < np.count_nonzero(many == 0.0) < len(many)   # overlapping ones among them
