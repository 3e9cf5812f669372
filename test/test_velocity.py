"""
The velocity walk: one stride a command (vx, vy, wz), walked from rest or from a running walk.

A command held walks an arc with the feet hip_width apart across it; each stride keeps the
step limits and names those that cut it; no two soles come closer than ``foot.min_gap_m``
(swing included: it goes around the stance foot); the walk ends at rest with the
feet side by side; it keeps the exact ZMP 15 mm inside the support (MuJoCo inverse
dynamics, 1 kHz) and walks free-standing in MuJoCo; a takeover of one velocity walk by the
next is continuous; the request re-plans it bit for bit; the CLI's ``--cmd-vel`` plans a
schedule.
"""

import math
import subprocess
import sys

from biped_gait_planner.core.errors import ParameterError
from biped_gait_planner.core.params import GaitParams
from biped_gait_planner.core.planner import plan_from_request, plan_walk
from biped_gait_planner.core.stability import contact_points
from biped_gait_planner.core.strides import landing, plan_strides, StrideLimits
from biped_gait_planner.core.turns import sole_gap_m
from biped_gait_planner.core.velocity import commands_at_steps
import numpy as np
import pytest
from test_side_steps import check_exact_margin_and_simulation

PARAMS = GaitParams()
LIMITS = StrideLimits.of(PARAMS)
SOLE = LIMITS.sole
WIDTH = PARAMS.leg.hip_width_m
#: The velocity walk of the issue: an arc for 10 s, side steps for 4 s, then zero.
SCHEDULE = [(0.0, 0.15, 0.0, 0.3), (10.0, 0.0, 0.05, 0.0), (14.0, 0.0, 0.0, 0.0)]
RIGHT, LEFT = (0.0, -WIDTH / 2, 0.0), (0.0, WIDTH / 2, 0.0)


@pytest.fixture(scope='module')
def walk():
    return plan_walk(PARAMS, strides=commands_at_steps(SCHEDULE, PARAMS))


def test_a_straight_stride_lands_one_stride_ahead_across_the_walk():
    strides = plan_strides(RIGHT, 0, [(0.2, 0.0, 0.0)] * 2, LIMITS)
    assert strides.swing_feet == (0, 1, 0)
    expected = [(0.18, WIDTH / 2, 0.0), (0.36, -WIDTH / 2, 0.0), (0.36, WIDTH / 2, 0.0)]
    np.testing.assert_allclose(strides.landings, expected, atol=1e-12)
    assert strides.limited == ()


def test_each_limit_that_cuts_a_command_is_named_once():
    strides = plan_strides(RIGHT, 0, [(1.0, 0.0, 0.0), (-1.0, 0.0, 0.0)], LIMITS)
    assert strides.landings[0][0] == pytest.approx(PARAMS.step.length_m)
    assert strides.landings[1][0] == pytest.approx(PARAMS.step.length_m - PARAMS.step.max_back_m)
    assert strides.limited == ('step.length_m', 'step.max_back_m')
    side = plan_strides(RIGHT, 0, [(0.0, 0.05, 0.0)] * 4, LIMITS)
    assert side.limited == ('step.max_side_m',)
    y = [p[1] for p in side.landings]   # left, right, left, right, then the stop (left)
    # The left foot leads out by step.max_side_m, the right one closes up to hip_width.
    np.testing.assert_allclose(np.diff([WIDTH / 2] + y[0:4:2]), PARAMS.step.max_side_m)
    np.testing.assert_allclose(np.array(y[0:4:2]) - np.array(y[1:4:2]), WIDTH, atol=1e-12)
    assert y[4] - y[3] == pytest.approx(WIDTH)
    turn = plan_strides(RIGHT, 0, [(0.0, 0.0, 5.0)], LIMITS)
    assert 'step.max_turn_rad' in turn.limited


def test_a_turn_towards_the_stance_foot_is_cut_to_keep_the_soles_apart():
    # The left foot turning left, half a sole ahead, swings its inner heel towards the right.
    inward = landing(RIGHT, 0, 0.135, 0.0, 0.27, WIDTH)
    assert sole_gap_m(inward, RIGHT, SOLE) < PARAMS.foot.min_gap_m
    strides = plan_strides(RIGHT, 0, [(0.15, 0.0, 0.3)], LIMITS)
    assert strides.limited == ('foot.min_gap_m',)
    assert sole_gap_m(strides.landings[0], RIGHT, SOLE) == pytest.approx(
        PARAMS.foot.min_gap_m, abs=1e-9)
    assert 0.2 < strides.landings[0][2] < 0.27


def test_the_schedule_gives_each_step_the_command_in_force_at_its_swing():
    commands = commands_at_steps(SCHEDULE, PARAMS)
    starts = 0.6 + 0.9 * np.arange(len(commands))
    assert all(starts < 14.0) and 0.6 + 0.9 * len(commands) >= 14.0
    for t, c in zip(starts, commands):
        assert c == ((0.15, 0.0, 0.3) if t < 10.0 else (0.0, 0.05, 0.0))
    for bad, why in (([(0.0, 0.1, 0.0, 0.0)], 'the last command must be zero'),
                     ([(1.0, 0.0, 0.0, 0.0)], 'start at 0'),
                     ([(0.0, math.nan, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)], 'finite')):
        with pytest.raises(ParameterError, match=why):
            commands_at_steps(bad, PARAMS)


def test_the_velocity_walk_ends_at_rest_side_by_side_and_keeps_the_soles_apart(walk):
    col = {n: i for i, n in enumerate(walk.channels)}
    t = walk.check_times_s()
    pos, vel, _ = walk.sample_cartesian(t)
    assert np.abs(vel[-1]).max() < 1e-9 and np.abs(vel[0]).max() < 1e-9
    end = pos[-1]
    assert end[col['left_foot_yaw']] == end[col['right_foot_yaw']] == pytest.approx(
        end[col['hip_yaw']])
    assert 2.5 < end[col['hip_yaw']] < 3.0   # 11 strides of up to 0.27 rad (some cut)
    poses = [np.column_stack([pos[:, col[f'{s}_ankle_x']], pos[:, col[f'{s}_ankle_y']],
                              pos[:, col[f'{s}_foot_yaw']]]) for s in ('left', 'right')]
    gaps = np.array([sole_gap_m(tuple(a), tuple(b), SOLE) for a, b in zip(*poses)])
    points = contact_points(walk, t, walk.positions(t, local=True))
    both = ~np.isnan(points[0][0]) & ~np.isnan(points[1][0])
    assert gaps[both].min() >= PARAMS.foot.min_gap_m - 1e-9
    # In the air the swing goes around the stance foot (.detour): its outline keeps the gap
    # too, to 0.1 mm where the foot has just lifted or is about to land (the detour rises
    # from rest there).
    assert gaps.min() >= PARAMS.foot.min_gap_m - 1e-4
    assert set(walk.limited) == {'foot.min_gap_m', 'step.max_side_m'}
    jumps = walk.jumps(walk.event_times())
    assert jumps['position'] < 1e-6 and jumps['velocity'] < 1e-5


def test_the_velocity_walk_keeps_its_exact_margin_and_walks_in_simulation(walk):
    report = check_exact_margin_and_simulation(walk, 'velocity walk')
    assert report.max_yaw_rad < math.radians(3.0)


def test_a_velocity_walk_re_plans_from_its_request_bit_for_bit(walk):
    again = plan_from_request(walk.request)
    t = walk.check_times_s()
    assert np.array_equal(walk.sample(t).joint_position, again.sample(t).joint_position)
    assert np.array_equal(walk.sample(t).position, again.sample(t).position)


def test_a_velocity_walk_takes_over_a_velocity_walk_continuously():
    first = plan_walk(PARAMS, strides=[(0.15, 0.0, 0.3)] * 3, start_x_m=0.2, start_y_m=-0.1,
                      start_yaw_rad=0.7)
    for t_b in first.boundary_times_s()[:3]:
        state = first.boundary_state(t_b)
        assert not state.front_rolls   # its feet land flat: the next walk inherits them so
        nxt = plan_walk(PARAMS, start=state, strides=[(0.1, 0.03, -0.2)] * 3)
        assert nxt.min_margin_m >= 0.015
        a, b = first.sample(np.array([t_b])), nxt.sample(np.array([0.0]))
        assert np.abs(a.position - b.position).max() < 1e-9
        assert np.abs(a.velocity - b.velocity).max() < 1e-9
        assert np.abs(a.joint_position - b.joint_position).max() < 1e-9


@pytest.mark.parametrize('overrides, name', [({'walk.lateral': False}, 'walk.lateral'),
                                             ({'terrain.type': 'stairs'}, 'terrain.type')])
def test_a_velocity_walk_is_refused_where_it_cannot_walk(overrides, name):
    with pytest.raises(ParameterError, match=name):
        plan_walk(PARAMS.with_overrides(overrides), strides=[(0.1, 0.0, 0.0)])
    with pytest.raises(ParameterError, match='goal_x_m'):
        plan_walk(PARAMS, goal_x_m=1.0, strides=[(0.1, 0.0, 0.0)])


def test_the_cli_plans_a_velocity_walk(tmp_path):
    out = tmp_path / 'v.csv'
    cmd = [sys.executable, '-m', 'biped_gait_planner.cli.main', 'walk', '--cmd-vel',
           '0 0.2 0 0.2; 2 0 0 0', '--out', str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    header = out.read_text().splitlines()[0].split(',')
    table = np.loadtxt(out, delimiter=',', skiprows=1)
    yaw = table[-1, header.index('hip_yaw')]
    assert yaw == pytest.approx(0.2 * 0.9 * len(commands_at_steps(
        [(0.0, 0.2, 0.0, 0.2), (2.0, 0.0, 0.0, 0.0)], PARAMS)), abs=1e-9)
    bad = subprocess.run(cmd[:5] + ['0 0.2 0 0.2'] + cmd[6:], capture_output=True, text=True)
    assert bad.returncode == 2 and 'the last command must be zero' in bad.stderr


def test_a_walk_to_a_goal_takes_over_a_velocity_walk_that_has_turned():
    # at every boundary: mid-turn (the feet turned apart) and after the turn
    turned = plan_walk(PARAMS, strides=[(0.15, 0.0, 0.3)] * 4 + [(0.15, 0.0, 0.0)] * 3)
    taken = apart = 0
    for t_b in turned.boundary_times_s()[:-1]:
        state = turned.boundary_state(t_b)
        facing = state.facing()
        front, rear = (float(f.yaw_rad or 0.0) for f in (state.front, state.rear))
        assert facing.heading_rad == pytest.approx(front)   # the frame of the front foot
        assert facing.front.yaw_rad == 0.0
        assert facing.rear.yaw_rad == pytest.approx(rear - front)
        apart += abs(rear - front) > 0.1
        x, y = (float(v) for v in turned.sample_cartesian(np.array([t_b]))[0][0][[6, 11]])
        h = facing.heading_rad
        goal = plan_walk(PARAMS, start=facing, goal_x_m=x + math.cos(h), goal_y_m=y + math.sin(h),
                         goal_yaw_rad=h)
        assert goal.min_margin_m >= 0.015
        a, b = turned.sample(np.array([t_b])), goal.sample(np.array([0.0]))
        assert np.abs(a.position - b.position).max() < 1e-9
        assert np.abs(a.velocity - b.velocity).max() < 1e-9
        assert np.abs(a.joint_position - b.joint_position).max() < 1e-9
        end = goal.sample_cartesian(np.array([goal.duration_s]))[0][0]
        assert (end[6], end[11]) == pytest.approx((x + math.cos(h), y + math.sin(h)), abs=1e-9)
        again = plan_from_request(goal.request)
        assert np.array_equal(again.sample(goal.check_times_s()).position,
                              goal.sample(goal.check_times_s()).position)
        taken += 1
    assert taken == len(turned.boundary_times_s()) - 1 and apart >= 3
