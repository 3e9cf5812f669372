"""Whole walks: rest at both ends, alternation, continuity, takeover, terrain, legs (SPEC 6-9)."""

import json

from biped_gait_planner.core import swings
from biped_gait_planner.core.assembly import STOP_SETTLE_S
from biped_gait_planner.core.errors import ParameterError, PlanningError
from biped_gait_planner.core.legs import leg_fk
from biped_gait_planner.core.params import GaitParams
from biped_gait_planner.core.planner import plan_from_request, plan_walk
from biped_gait_planner.core.step import foot_geometry
import numpy as np
import pytest
import yaml

#: These tests are of the sagittal walk (walk.lateral false) and its planar robot.
SAGITTAL = GaitParams().with_overrides({'walk.lateral': False})

EPS = 1e-7


def _params(**overrides):
    return SAGITTAL.with_overrides({k.replace('__', '.'): v for k, v in overrides.items()})


@pytest.fixture(scope='module')
def table1_walk():
    return plan_walk(SAGITTAL)


def test_walk_starts_and_ends_standing_at_rest(table1_walk):
    plan = table1_walk
    s = plan.sample([0.0, plan.duration_s, plan.duration_s + 5.0])
    for row in range(3):
        np.testing.assert_allclose(s.velocity[row], 0.0, atol=1e-12)
        np.testing.assert_allclose(s.acceleration[row], 0.0, atol=1e-9)
        lx, rx, hx = s.position[row, [0, 3, 6]]
        assert lx == pytest.approx(rx, abs=1e-12) and hx == pytest.approx(lx, abs=1e-12)
        np.testing.assert_allclose(s.position[row, [2, 5, 8]], 0.0, atol=1e-12)
    assert s.position[0, 6] == pytest.approx(0.0, abs=1e-12)
    assert s.position[1, 6] == pytest.approx(6 * 0.25)
    # the feet stand still at 7 T_c + T_d; the ZMP hip comes to rest STOP_SETTLE_S later
    assert plan.duration_s == pytest.approx(7 * 0.9 + 0.15 + STOP_SETTLE_S)


def test_feet_alternate_right_first_and_rest_flat_when_not_swinging(table1_walk):
    plan = table1_walk
    assert plan.swing_feet == (1, 0, 1, 0, 1, 0, 1)
    t = plan.grid(200.0)
    s = plan.sample(t)
    swinging = np.zeros((len(t), 2), dtype=bool)
    for start, foot in zip(plan.swing_start_s, plan.swing_feet):
        swinging[(t > start) & (t < start + 1.05), foot] = True
    for foot in range(2):
        still = ~swinging[:, foot]
        np.testing.assert_allclose(s.velocity[still, 3 * foot:3 * foot + 3], 0.0, atol=1e-12)
        np.testing.assert_allclose(s.position[still, 3 * foot + 2], 0.0, atol=1e-12)
    assert swinging.any(axis=0).all()


@pytest.mark.parametrize('overrides, c2', [
    ({}, True),
    ({'walk__contact': 'knots', 'timing__contact_overlap_s': 0.0, 'zmp__min_margin_m': -0.005},
     True),
    ({'zmp__model': 'multibody', 'terrain__type': 'stairs'}, True),
    ({'walk__method': 2}, False),
    ({'walk__method': 1, 'walk__via_velocities': [0.4, 1.0, 0.4, 0.1, 0.0, -0.1, 0.0, 0.0]},
     False),
])
def test_continuity_of_the_whole_walk(overrides, c2):
    plan = plan_walk(_params(**overrides))
    j = plan.jumps(plan.event_times(), EPS)
    assert j['position'] < 1e-5 and j['joint_position'] < 1e-5
    assert j['velocity'] < 1e-3 and j['joint_velocity'] < 1e-3
    if c2:
        assert j['acceleration'] < 5e-3 and j['joint_acceleration'] < 5e-3
    else:
        assert j['acceleration'] > 0.05         # methods 1-2 are C1 only, and it shows


def test_hip_is_periodic_in_the_steady_steps():
    plan = plan_walk(SAGITTAL.with_overrides({'hip.mode': 'offsets',
                                              'walk.allow_infeasible': True}))
    t = np.linspace(1.0, 1.9, 91)
    a, b = plan.sample(t), plan.sample(t + 0.9)
    np.testing.assert_allclose(b.position[:, 6] - a.position[:, 6], 0.25, atol=1e-9)
    np.testing.assert_allclose(b.position[:, 7], a.position[:, 7], atol=1e-9)
    np.testing.assert_allclose(b.velocity[:, 6:8], a.velocity[:, 6:8], atol=1e-9)
    knots = plan.sample([2 * 0.9 + 0.15, 3 * 0.9])        # swing 2 (support foot at 0.5)
    np.testing.assert_allclose(knots.position[:, 6], [0.5 - 0.10, 0.5 + 0.11], atol=1e-9)


def test_goal_gives_smallest_step_count_with_short_enough_steps():
    plan = plan_walk(SAGITTAL, start_x_m=1.0, goal_x_m=2.1)
    assert plan.num_steps == 5                              # 1.1 m / 0.25 m -> 5 steps of 0.22
    assert plan.start_x_m == pytest.approx(1.0) and plan.goal_x_m == pytest.approx(2.1)
    steps = np.diff([f.x_m for f in plan.footholds[1:]])
    np.testing.assert_allclose(steps, 0.22)
    with pytest.raises(ParameterError, match='goal_x_m'):
        plan_walk(SAGITTAL, start_x_m=1.0, goal_x_m=0.5)
    with pytest.raises(ParameterError, match='walk.num_steps'):
        plan_walk(SAGITTAL, goal_x_m=3000.0)


@pytest.mark.parametrize('method', [2, 3])
def test_takeover_at_a_step_boundary_has_no_jump(method):
    params = _params(walk__method=method)
    old = plan_walk(params)
    state = old.boundary_state(2.0)
    assert state.time_s == pytest.approx(2.7)
    changed = params.with_overrides({'step.length_m': 0.23, 'timing.step_period_s': 1.0,
                                     'timing.apex_time_s': 0.55})
    new = plan_walk(changed, goal_x_m=3.0, start=state)
    a, b = old.at_time(state.time_s), new.at_time(0.0)
    assert np.abs(a.position - b.position).max() < 1e-12
    assert np.abs(a.velocity - b.velocity).max() < 1e-12
    assert np.abs(a.joint_velocity - b.joint_velocity).max() < 1e-9
    if method == 3:
        assert np.abs(a.acceleration - b.acceleration).max() < 1e-9
    assert new.goal_x_m == pytest.approx(3.0)
    j = new.jumps(new.event_times(), EPS)
    assert j['position'] < 1e-5 and j['velocity'] < 1e-3


def test_request_round_trip_replans_the_identical_walk():
    params = _params(terrain__type='rough', terrain__foothold_heights_m=[0.01, 0.0, 0.02, 0.0],
                     terrain__foothold_slopes_rad=[0.05, 0.0, 0.0, -0.05], walk__num_steps=4)
    rough = plan_walk(params)
    again = plan_from_request(json.loads(json.dumps(rough.request)))
    t = rough.grid(250.0)
    np.testing.assert_array_equal(again.sample(t).position, rough.sample(t).position)
    takeover = plan_walk(SAGITTAL, goal_x_m=2.0, start=plan_walk(SAGITTAL)
                         .boundary_state(1.0))
    # As JSON, and as bags store it: YAML (safe_dump takes plain Python values only).
    for text, load in ((json.dumps, json.loads), (yaml.safe_dump, yaml.safe_load)):
        again = plan_from_request(load(text(takeover.request)))
        np.testing.assert_array_equal(again.sample(t).joint_position,
                                      takeover.sample(t).joint_position)


@pytest.mark.parametrize('lateral', [False, True])
def test_a_plan_does_not_depend_on_what_was_planned_before(lateral):
    # the swing cache's keys round to 12 digits: walks from other starts fill it with swings
    # 1e-16 m apart from this walk's; re-planned after them, the walk must be the same bit for
    # bit (it was 2.6e-14 m off, 8.7e-12 m sagittal, when its swings came from their entries)
    params = GaitParams().with_overrides({'walk.lateral': lateral})
    t = np.linspace(0.0, 5.0, 1001)
    swings.SWINGS.clear()
    alone = plan_walk(params, start_x_m=0.5, goal_x_m=2.5).sample(t).position
    for start in (0.1, 0.3, 0.6, 1.3):
        swings.SWINGS.clear()
        plan_walk(params, start_x_m=start, goal_x_m=start + 1.0)
        after = plan_walk(params, start_x_m=0.5, goal_x_m=2.5).sample(t).position
        np.testing.assert_array_equal(after, alone, err_msg=f'after a walk from {start} m')


def test_ik_then_fk_returns_the_planned_poses(table1_walk):
    plan = table1_walk
    s = plan.sample(plan.grid(100.0))
    leg = plan.params.leg
    for foot in range(2):
        a, k, an = (s.joint_position[:, 3 * foot + i] for i in range(3))
        assert (k >= 0.0).all()                              # the knee bends forward
        _, ankle, pitch = leg_fk(a, k, an, s.position[:, 6], s.position[:, 7],
                                 leg.thigh_length_m, leg.shank_length_m)
        np.testing.assert_allclose(ankle[0], s.position[:, 3 * foot], atol=1e-12)
        np.testing.assert_allclose(ankle[1], s.position[:, 3 * foot + 1], atol=1e-12)
        np.testing.assert_allclose(pitch, s.position[:, 3 * foot + 2], atol=1e-12)


def test_joint_velocities_are_the_derivatives_of_the_angles(table1_walk):
    t = np.linspace(0.3, 6.0, 500)
    h = 1e-6
    s, a, b = table1_walk.sample(t), table1_walk.sample(t - h), table1_walk.sample(t + h)
    np.testing.assert_allclose((b.joint_position - a.joint_position) / (2 * h),
                               s.joint_velocity, atol=1e-4)
    np.testing.assert_allclose((b.joint_velocity - a.joint_velocity) / (2 * h),
                               s.joint_acceleration, atol=2e-2)


def test_unreachable_pose_names_the_leg_parameter():
    with pytest.raises(ParameterError) as info:
        plan_walk(_params(leg__thigh_length_m=0.25, leg__shank_length_m=0.25,
                          zmp__model='point'))
    assert info.value.name == 'leg.thigh_length_m'
    assert 'legs must reach every planned ankle pose' in str(info.value)


TERRAINS = {
    'level': {},
    'rough': {'terrain__type': 'rough', 'terrain__foothold_heights_m': [0.01, 0.02, 0.0, -0.01,
                                                                        0.0, 0.01],
              'terrain__foothold_slopes_rad': [0.05, 0.0, -0.05, 0.0, 0.1, 0.0]},
    'stairs': {'terrain__type': 'stairs', 'terrain__stair_height_m': 0.04,
               'terrain__num_stairs': 3},
    'obstacles': {'terrain__type': 'obstacles', 'terrain__obstacles_m': [0.38, 0.02, 0.015],
                  'terrain__clearance_m': 0.01},
}


@pytest.mark.parametrize('terrain', sorted(TERRAINS))
def test_pivot_contact_keeps_every_sole_point_above_ground_on_every_terrain(terrain):
    plan = plan_walk(_params(**TERRAINS[terrain]))
    g = foot_geometry(plan.params)
    t = plan.grid(500.0)
    s = plan.sample(t)
    for foot in range(2):
        x, z, p = (s.position[:, 3 * foot + i] for i in range(3))
        for along in np.linspace(-g.heel_length_m, g.toe_length_m, 9):
            sx, sz = g.sole_point(x, z, p, along)
            if terrain == 'rough':
                continue            # rough ground between footholds: checked by the planner
            assert (sz - plan.ground.height(sx)).min() > -1e-6
            for x0, x1, h in plan.ground.boxes():   # distance to the box >= clearance
                dx = np.maximum(np.maximum(x0 - sx, sx - x1), 0.0)
                assert (np.hypot(dx, np.maximum(sz - h, 0.0)) >= 0.01 - 1e-6).all()
    assert plan.contact_report['max_sink_m'] < 1e-6 and plan.contact_report['max_slip_m'] == 0


def test_stairs_climb_and_the_hip_rises_with_them():
    plan = plan_walk(_params(**TERRAINS['stairs']))
    s = plan.sample([0.0, plan.duration_s])
    assert s.position[1, 1] == pytest.approx(3 * 0.04 + 0.07)
    assert s.position[1, 7] - s.position[0, 7] == pytest.approx(3 * 0.04)
    heights = [f.height_m for f in plan.footholds]
    assert heights == [0.0, 0.0, 0.04, 0.08, 0.12, 0.12, 0.12, 0.12]


def test_rough_terrain_footholds_and_missing_values():
    plan = plan_walk(_params(**TERRAINS['rough']))
    assert [f.height_m for f in plan.footholds[2:]] == [0.01, 0.02, 0.0, -0.01, 0.0, 0.01]
    s = plan.sample([plan.duration_s])
    assert s.position[0, 2] == pytest.approx(0.0) and s.position[0, 1] == pytest.approx(
        0.01 + 0.07)
    with pytest.raises(PlanningError, match='terrain.foothold_heights_m'):
        plan_walk(_params(**TERRAINS['rough'], walk__num_steps=8))


def test_obstacle_raises_the_apex_and_bad_obstacles_fail_naming_the_step():
    level = plan_walk(SAGITTAL).sample(np.linspace(0, 3, 601)).position[:, 1].max()
    box = plan_walk(_params(**TERRAINS['obstacles'])).sample(
        np.linspace(0, 3, 601)).position[:, 1].max()
    assert box > level
    # a box where a foot would land: the footholds move off it
    moved = plan_walk(_params(terrain__type='obstacles', terrain__obstacles_m=[0.45, 0.1, 0.02]))
    assert all(f.x_m + 0.08 <= 0.45 - 0.02 or f.x_m - 0.08 >= 0.55 + 0.02
               for f in moved.footholds)
    with pytest.raises(PlanningError, match=r'step \d+: box 1 .* cannot be stepped over'):
        plan_walk(_params(terrain__type='obstacles', terrain__obstacles_m=[0.45, 0.25, 0.02]))


def test_a_step_shorter_than_the_foot_angles_allow_rolls_the_foot_less():
    # 5 cm: the toe-off ankle (rolled 0.5 rad over the toe) would lie ahead of the landing's
    # heel-strike ankle; the swing rolls its foot by the angles scaled down with its length
    plan = plan_walk(GaitParams(), goal_x_m=0.05)
    assert plan.feasibility.reason is None and plan.min_margin_m >= 0.01
    pitch = plan.sample(plan.grid(200.0), efforts=False).position[:, 2]  # left foot pitch
    assert 0.01 < pitch.max() < 0.5 * 0.05 / 0.09


def test_positions_and_paths_are_the_sampled_positions():
    plan = plan_walk(_params(**TERRAINS['stairs']))
    t = np.concatenate([plan.grid(200.0), [plan.duration_s + 1.0]])
    pos = plan.sample_cartesian(t)[0]
    np.testing.assert_array_equal(plan.positions(t), pos)
    every = plan.paths(interval_s=0.1)
    hip = plan.paths(interval_s=0.1, names=('hip',))
    assert set(every) == {'hip', 'left_ankle', 'right_ankle'} and set(hip) == {'hip'}
    for a, b in zip(every['hip'], hip['hip']):
        np.testing.assert_array_equal(a, b)
    times, xyz, pitch, yaw = every['left_ankle']
    assert not yaw.any()   # a sagittal walk faces +x
    left = plan.sample_cartesian(times)[0]
    np.testing.assert_allclose(xyz[:, [0, 2]], left[:, [0, 1]], atol=1e-15)
    np.testing.assert_allclose(pitch, left[:, 2], atol=1e-15)
    assert np.all(xyz[:, 1] == 0.5 * plan.params.leg.hip_width_m)
    with pytest.raises(ValueError, match='names = .*must be some of'):
        plan.paths(names=('pelvis',))


def test_max_reach_is_the_longest_hip_ankle_distance(table1_walk):
    plan = table1_walk
    t = plan.grid(1000.0)
    pos = plan.positions(t)
    dense = max(np.hypot(pos[:, col] - pos[:, 6], pos[:, col + 1] - pos[:, 7]).max()
                for col in (0, 3))
    assert plan.max_reach_m == pytest.approx(dense, abs=1e-4)


@pytest.mark.parametrize('lateral', [False, True])
def test_sampling_a_block_at_a_time_gives_each_sample_as_alone(monkeypatch, lateral):
    import biped_gait_planner.core.walk as walk_module
    plan = plan_walk(GaitParams().with_overrides({'walk.lateral': lateral}), goal_x_m=1.0,
                     **({'goal_y_m': 0.3, 'goal_yaw_rad': 1.0} if lateral else {}))
    t = plan.grid(1000.0)
    monkeypatch.setattr(walk_module, 'SAMPLE_BLOCK', len(t))
    whole = plan.sample(t)   # one block
    monkeypatch.setattr(walk_module, 'SAMPLE_BLOCK', 777)
    blocks = plan.sample(t)
    for name in ('t_s', 'position', 'velocity', 'acceleration', 'joint_position',
                 'joint_velocity', 'joint_acceleration', 'joint_effort', 'zmp_x_m', 'zmp_y_m'):
        a, b = getattr(whole, name), getattr(blocks, name)
        assert (a is None) == (b is None) == (name == 'zmp_y_m' and not lateral), name
        assert a is None or np.array_equal(a, b), name
    assert plan.sample(t, efforts=False).joint_effort is None
