"""
Walking in 3D (issue 15): the lateral channels, the hip sway, the lateral ZMP and its check.

``walk.lateral: true`` adds ``left_ankle_y``, ``right_ankle_y`` and ``hip_y`` after the nine
sagittal channels and twelve joints; the hip y is fitted like the hip x so that the lateral ZMP
of the URDF's bodies stays over the feet. With ``walk.lateral: false`` the sagittal walk is
planned by the code of the sagittal walk alone.
"""

import csv
from dataclasses import replace
import pickle

from biped_gait_planner.cli.main import main
from biped_gait_planner.core import lateral as lateral_module, zmp_hip
from biped_gait_planner.core.errors import PlanningError
from biped_gait_planner.core.lateral import LATERAL_CHANNELS, lateral_support, LEAD_IN_S
from biped_gait_planner.core.legs import JOINT_NAMES
from biped_gait_planner.core.legs3d import JOINT_NAMES_3D
from biped_gait_planner.core.params import GaitParams, PAPER_SCHEDULE
from biped_gait_planner.core.planner import plan_walk
from biped_gait_planner.core.stability import contact_points
from biped_gait_planner.core.walk import CARTESIAN_CHANNELS
import numpy as np
import pytest

LATERAL = {'walk.lateral': True}
FIELDS = ('position', 'velocity', 'acceleration', 'joint_position', 'joint_velocity',
          'joint_acceleration', 'zmp_x_m')


@pytest.fixture(scope='module')
def walk3d():
    """Return the default walk in 3D."""
    return plan_walk(GaitParams().with_overrides(LATERAL))


def test_the_default_walk_is_the_3d_walk():
    default = plan_walk(GaitParams())
    assert default.lateral is not None and default.channels[-6:] == LATERAL_CHANNELS
    assert default.joint_names == JOINT_NAMES_3D
    assert default.sample(np.array([1.0])).zmp_y_m is not None


def test_lateral_false_is_the_sagittal_walk_sample_for_sample(monkeypatch):
    sagittal = GaitParams().with_overrides({'walk.lateral': False})
    reference = plan_walk(sagittal)
    # the sagittal walk never enters the lateral code: it would fail if it did
    for name in ('lateral_samples', 'lateral_support', 'legs_reaction_3d', 'lead_in'):
        monkeypatch.setattr(lateral_module, name, None)
    explicit = plan_walk(sagittal)
    t = reference.grid(1000.0)
    a, b = reference.sample(t), explicit.sample(t)
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.zmp_y_m is None and b.zmp_y_m is None
    assert explicit.lateral is None
    assert explicit.channels == CARTESIAN_CHANNELS and explicit.joint_names == JOINT_NAMES
    assert b.position.shape == (len(t), 9) and b.joint_position.shape == (len(t), 6)
    assert reference.summary == explicit.summary
    assert 'lateral_margin_m' not in explicit.summary
    assert 'hip_y' not in explicit.boundary_state(2.0).to_mapping()


def test_channels_and_joints_of_a_3d_walk(walk3d):
    assert walk3d.channels == CARTESIAN_CHANNELS + LATERAL_CHANNELS
    assert walk3d.joint_names == JOINT_NAMES_3D and len(JOINT_NAMES_3D) == 12
    assert JOINT_NAMES_3D[:6] == ('left_hip_yaw', 'left_hip_roll', 'left_hip_pitch',
                                  'left_knee_pitch', 'left_ankle_pitch', 'left_ankle_roll')
    t = walk3d.grid(200.0)
    s = walk3d.sample(t)
    assert s.position.shape == (len(t), 15) and s.joint_position.shape == (len(t), 12)
    np.testing.assert_array_equal(s.position[:, 12:], 0.0)   # it faces +x throughout
    half = 0.5 * walk3d.params.leg.hip_width_m
    np.testing.assert_array_equal(s.position[:, 9], half)    # the feet do not move sideways
    np.testing.assert_array_equal(s.position[:, 10], -half)
    np.testing.assert_array_equal(s.velocity[:, 9:11], 0.0)
    one = walk3d.at_time(1.234)
    np.testing.assert_allclose(one.position[0], walk3d.sample(np.array([1.234])).position[0])
    paths = walk3d.paths(names=['hip'])
    np.testing.assert_allclose(paths['hip'][1][:, 1], walk3d.positions(paths['hip'][0])[:, 11])


def test_hip_sways_over_the_stance_foot_and_rests_centred(walk3d):
    p = walk3d.params
    assert walk3d.lead_s == LEAD_IN_S
    assert walk3d.swing_start_s[0] == LEAD_IN_S
    ends = walk3d.sample(np.array([0.0, walk3d.duration_s]))
    for row in range(2):  # at rest, centred between the feet
        assert ends.position[row, 11] == pytest.approx(0.0, abs=1e-12)
        assert ends.velocity[row, 11] == pytest.approx(0.0, abs=1e-12)
        assert ends.acceleration[row, 11] == pytest.approx(0.0, abs=1e-9)
    # C2: no jump of the hip y or its rate and acceleration at any knot
    knots = walk3d.lateral.hip_y.x[1:-1]
    before, after = walk3d.sample_cartesian(knots - 1e-8), walk3d.sample_cartesian(knots + 1e-8)
    for order in range(3):
        assert np.abs(before[order][:, 11] - after[order][:, 11]).max() < 1e-5, order
    # in the middle of each single support the hip is well over the stance foot's side
    t = walk3d.swing_start_s + walk3d.step_times.single_support_middle_s
    y = walk3d.positions(t)[:, 11]
    stance = np.where(np.asarray(walk3d.swing_feet) == 1, 1.0, -1.0)  # right swings: left
    assert np.all(stance * y > 0.03), y
    assert np.all(np.abs(y) < 0.5 * p.leg.hip_width_m)


def test_lateral_zmp_stays_over_the_feet_and_is_reported(walk3d):
    t = walk3d.check_times_s()
    s = walk3d.sample(t)
    lo, hi, _ = lateral_support(walk3d, contact_points(walk3d, t, s.position), s.position)
    inside = np.minimum(s.zmp_y_m - lo, hi - s.zmp_y_m)
    assert inside.min() > walk3d.params.zmp.margin_y_m  # the reference's margin, kept
    summary = walk3d.summary
    assert min(summary['lateral_margin_m'],
               summary['double_support_lateral_margin_m']) == pytest.approx(inside.min())
    assert walk3d.feasibility.zmp_outside_y_m == pytest.approx(-inside.min())
    assert walk3d.infeasibility is None
    assert 'max_abs_hip_y_vel' in summary and 'max_abs_left_hip_roll_vel' in summary


def test_a_walk_whose_lateral_zmp_leaves_the_feet_is_refused_by_name(walk3d):
    # a takeover of a walk pushed sideways: the hip moves left at 0.5 m/s at the boundary
    state = walk3d.boundary_state(2.5)
    pushed = replace(state, hip_y=(state.hip_y[0], 0.5, 0.0))
    with pytest.raises(PlanningError, match=r'step \d+: lateral ZMP \d+ mm (left|right) of '
                                            r'the (single|double) support \[.*\] m \(y\) at '
                                            r't = [\d.]+ s \(zmp.min_margin_m = 0.01\)'):
        plan_walk(walk3d.params, goal_x_m=1.5, start=pushed)
    anyway = plan_walk(walk3d.params.with_overrides({'walk.allow_infeasible': True}),
                       goal_x_m=1.5, start=pushed)
    assert 'lateral ZMP' in anyway.infeasibility
    assert anyway.feasibility.zmp_outside_y_m > 0.005
    assert anyway.summary['lateral_margin_m'] < -0.005


def test_takeover_continues_the_sway(walk3d):
    state = walk3d.boundary_state(2.5)
    assert state.hip_y is not None
    again = type(state).from_mapping(state.to_mapping())
    assert again.hip_y == state.hip_y
    new = plan_walk(walk3d.params, goal_x_m=1.5, start=again)
    assert new.lead_s == 0.0  # a running walk needs no lead-in
    old = walk3d.sample(np.array([state.time_s]))
    first = new.sample(np.array([0.0]))
    for name in ('position', 'velocity', 'acceleration'):
        np.testing.assert_allclose(getattr(first, name)[0, 11], getattr(old, name)[0, 11],
                                   atol=1e-9)
    assert new.infeasibility is None and new.summary['lateral_margin_m'] > 0.01


def test_walk_csv_has_the_lateral_columns_beside_the_sagittal_ones(tmp_path):
    out = tmp_path / 'walk3d.csv'
    assert main(['walk', '--out', str(out), '-p', 'walk.lateral:=true', '-p',
                 'walk.num_steps:=2', '--rate', '100']) == 0
    with open(out, newline='') as stream:
        rows = list(csv.reader(stream))
    header = rows[0]
    names = CARTESIAN_CHANNELS + LATERAL_CHANNELS
    expected = ['t'] + [c + s for c in names + JOINT_NAMES_3D for s in ('', '_vel', '_acc')]
    assert header == expected + ['zmp_x', 'zmp_y'] + [f'{j}_effort' for j in JOINT_NAMES_3D]
    assert len(set(header)) == len(header)
    table = np.array(rows[1:], dtype=float)
    column = {name: i for i, name in enumerate(header)}
    assert np.ptp(table[:, column['hip_y']]) > 0.05
    assert np.all(table[:, column['left_ankle_y']] == 0.06)


def test_a_3d_plan_crosses_processes_as_it_is(walk3d):
    # the node plans in a worker process and sends the plan with its figures made
    walk3d.summary
    again = pickle.loads(pickle.dumps(walk3d))
    t = walk3d.grid(100.0)
    a, b = walk3d.sample(t), again.sample(t)
    for name in FIELDS + ('zmp_y_m',):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert again.summary == walk3d.summary and again.lead_s == LEAD_IN_S


def test_the_planner_checks_the_support_polygon(walk3d, monkeypatch):
    # the default walk is inside it (the exact check of test_physics3d finds the same)
    assert walk3d.feasibility.min_margin_m >= walk3d.params.zmp.min_margin_m
    # without the ZMP pinned on the first swing foot's toe at the end of the lead-in, the
    # lateral reference is met (y inside the feet) but (x, y) leaves the polygon of the flat
    # left sole and the right toe edge: refused, by name
    # (the paper's schedule, where the first swing foot rolls over its toe at once)
    monkeypatch.setattr(zmp_hip, '_lead_pin', lambda plan: [])
    with pytest.raises(PlanningError, match=r'step 1: ZMP \(.*\) m \d+ mm outside the double '
                                            r'support polygon at t = 0\.6\d* s'):
        plan_walk(GaitParams().with_overrides(LATERAL | PAPER_SCHEDULE))


def test_the_lead_in_keeps_each_instant_one_time():
    # method 2's hip acceleration jumps with the feet's at the knots: after the lead-in's
    # shift a knot summed in two orders must still be one time, or the jump of one falls
    # 4e-16 s before the other's and the ZMP flies off the support there
    plan = plan_walk(GaitParams().with_overrides(LATERAL | {'walk.method': 2}))
    assert plan.infeasibility is None
    breaks = plan._merged.x
    assert np.all(np.diff(breaks) > 1e-9)
    for start in plan.swing_start_s:
        assert start in breaks
    assert plan.duration_s == breaks[-1]


def test_the_support_hull_distance_is_scipy_s_convex_hull_s():
    """The ZMP's distance beyond the support is the largest over the hull's facets (qhull)."""
    from biped_gait_planner.core.kernels import hull_outside
    from scipy.spatial import ConvexHull
    rng = np.random.default_rng(23)
    for corners in (4, 8):
        p = rng.normal(scale=0.1, size=(300, corners, 2))
        z = rng.normal(scale=0.15, size=(300, 2))
        got = hull_outside(p, z)
        want = [np.max(ConvexHull(q).equations @ np.append(zz, 1.0)) for q, zz in zip(p, z)]
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
        assert (got > 0).any() and (got < 0).any()
    # A repeated corner adds no edge; a NaN corner or ZMP makes no figure but NaN or -inf.
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [1, 1]], float)
    assert hull_outside(square[None], np.array([[0.5, 1.25]]))[0] == pytest.approx(0.25)
    assert hull_outside(square[None], np.array([[0.5, 0.4]]))[0] == pytest.approx(-0.4)
    assert np.isnan(hull_outside(square[None], np.array([[np.nan, 0.4]]))[0])
    assert hull_outside(np.full((1, 3, 2), np.nan), np.zeros((1, 2)))[0] == -np.inf
