"""The figures of a 3D walk (``cli/figures3d.py``): what they draw is the planned walk."""

from pathlib import Path

from biped_gait_planner.cli.figures3d import (FOOT_COLORS, front_animation, hip_y_figure,
                                              leg_points, polygon_instants, RATE_HZ,
                                              support_polygon, top_view, write_figures_3d)
from biped_gait_planner.core.lateral import columns_of, polygon_outside
from biped_gait_planner.core.params import GaitParams
from biped_gait_planner.core.planner import plan_walk
from biped_gait_planner.core.stability import contact_points
from matplotlib.colors import to_rgba
from matplotlib.path import Path as MplPath
import matplotlib.pyplot as plt
import numpy as np
from PIL import Image
import pytest
from scipy.spatial import ConvexHull

LATERAL = {'walk.lateral': True}


@pytest.fixture(scope='module')
def plan():
    return plan_walk(GaitParams().with_overrides(LATERAL))


def _line(ax, gid):
    lines = [line for line in ax.lines if line.get_gid() == gid]
    assert len(lines) == 1
    return lines[0].get_xydata()


def test_top_view_draws_a_footprint_per_rest_of_a_foot_where_the_footholds_are(plan):
    fig = top_view(plan, 'the walk')
    try:
        ax = fig.axes[0]
        prints = [p for p in ax.patches if p.get_gid().startswith('footprint')]
        heel = plan.params.foot.heel_length_m
        width = plan.params.foot.width_m
        # both feet at the start, then one footprint per swing
        assert len(prints) == plan.num_swings + 2 == 9
        for p in prints:
            left = p.get_gid() == 'footprint left'
            assert p.get_edgecolor() == to_rgba(FOOT_COLORS[0 if left else 1])
            assert p.get_width() == pytest.approx(heel + plan.params.foot.toe_length_m)
            assert p.get_height() == pytest.approx(width)
            centre_y = p.get_y() + 0.5 * width
            assert centre_y == pytest.approx(0.06 if left else -0.06)
        ankles = sorted(round(p.get_x() + heel, 9) for p in prints)
        holds = sorted({round(h.x_m, 9) for h in plan.footholds})
        # every foothold is stood on, the first and the last by both feet
        assert sorted(set(ankles)) == holds
        assert ankles.count(holds[0]) == 2 and ankles.count(holds[-1]) == 2
    finally:
        plt.close(fig)


def test_top_view_zmp_stays_inside_the_drawn_single_support_polygons(plan):
    fig = top_view(plan, 'the walk')
    try:
        ax = fig.axes[0]
        zmp = _line(ax, 'zmp')
        t = plan.grid(RATE_HZ)
        assert len(zmp) == len(t)
        times = plan.step_times
        polygons = [p for p in ax.patches if p.get_gid().startswith('support')]
        assert sorted(p.get_gid().split()[1] for p in polygons) == ['double'] * 3 + ['single'] * 3
        for p in polygons:
            kind, tk = p.get_gid().split()[1], float(p.get_gid().split()[2])
            path = MplPath(p.get_xy())
            if kind == 'single':
                # the whole single support of that swing: the stance foot stays flat
                start = plan.swing_start_s[np.searchsorted(plan.swing_start_s, tk) - 1]
                phase = (t > start + times.double_support_end_s + 0.01) & (
                    t < start + times.period_s - 0.01)
                assert phase.sum() > 100
                assert path.contains_points(zmp[phase]).all()
            else:
                z = plan.at_time(tk)
                assert path.contains_point((z.zmp_x_m[0], z.zmp_y_m[0]))
        # the hip sways laterally: no sagittal walk drawn in 3D
        hip_y = _line(ax, 'hip')[:, 1]
        assert hip_y.max() > 0.04 and hip_y.min() < -0.04
    finally:
        plt.close(fig)


def test_the_drawn_support_polygon_is_the_one_the_planner_checks(plan):
    for kind, tk in polygon_instants(plan):
        corners = support_polygon(plan, tk)
        if kind == 'single':   # the stance foot's sole; in double support both feet's
            assert len(corners) == 4 and np.ptp(corners[:, 1]) == pytest.approx(0.08)
        else:
            assert corners[:, 1].min() < -0.06 and corners[:, 1].max() > 0.06
        t = np.array([tk])
        s = plan.sample(t)
        points = contact_points(plan, t, s.position)
        core = polygon_outside(plan, points, s.position, s.zmp_x_m, s.zmp_y_m)[0]
        eq = ConvexHull(corners).equations
        drawn = np.max(eq[:, :2] @ [s.zmp_x_m[0], s.zmp_y_m[0]] + eq[:, 2])
        assert drawn == pytest.approx(core, abs=1e-12)
        assert drawn < 0.0  # the ZMP inside


def test_hip_y_figure_shades_the_stance_foot_and_the_zmp_stays_in_it(plan):
    fig = hip_y_figure(plan, 'the walk')
    try:
        ax = fig.axes[0]
        zmp = ax.lines[0].get_xydata()
        s = plan.sample(plan.grid(RATE_HZ))
        assert np.array_equal(zmp[:, 1], s.zmp_y_m)
        assert np.array_equal(ax.lines[1].get_ydata(), s.position[:, columns_of(plan.channels)[
            'hip_y']])
        single = ax.collections[0]
        regions = single.get_paths()
        assert len(regions) == plan.num_swings
        half = 0.5 * plan.params.foot.width_m
        for region in regions:
            v = region.vertices
            inside = (zmp[:, 0] > v[:, 0].min() + 0.01) & (zmp[:, 0] < v[:, 0].max() - 0.01)
            lo, hi = v[:, 1].min(), v[:, 1].max()
            assert hi - lo == pytest.approx(2 * half)  # one foot's width
            assert ((zmp[inside, 1] > lo) & (zmp[inside, 1] < hi)).all()
    finally:
        plt.close(fig)


def test_front_animation_legs_have_the_planned_lengths_and_every_frame_is_written(tmp_path):
    short = plan_walk(GaitParams().with_overrides({**LATERAL, 'walk.num_steps': 1}))
    s = short.sample(short.grid(50.0))
    col, leg = columns_of(short.channels), short.params.leg
    for f, (joint, knee) in enumerate(zip(*leg_points(short, s))):
        side = ('left', 'right')[f]
        ankle = s.position[:, [col[f'{side}_ankle_{axis}'] for axis in 'xyz']]
        assert np.linalg.norm(knee - ankle, axis=1) == pytest.approx(leg.shank_length_m,
                                                                     abs=1e-9)
        assert np.linalg.norm(knee - joint, axis=1) == pytest.approx(leg.thigh_length_m)
    fps = 4.0
    path = front_animation(short, tmp_path / 'front.gif', fps=fps)
    with Image.open(path) as gif:
        assert gif.format == 'GIF'
        assert gif.n_frames == len(np.arange(0.0, short.duration_s + 1e-9, 1.0 / fps))
        assert gif.size == (380, 520)


def test_write_figures_3d_plans_in_3d_whatever_walk_lateral_says(tmp_path, capsys):
    paths = []
    sagittal = GaitParams().with_overrides({'walk.lateral': False, 'walk.num_steps': 1})
    walks = (('w3d', {}, 'the walk'), ('w3d_bad', {'hip.mode': 'offsets'}, 'the offsets'))
    write_figures_3d(sagittal, tmp_path, paths, walks=walks, fps=2.0)
    assert [Path(p).name for p in paths] == ['w3d_top.png', 'w3d_hip_y.png', 'w3d_front.gif']
    assert 'no 3D figures of the offsets (hip.mode' in capsys.readouterr().err
    with Image.open(tmp_path / 'w3d_top.png') as top, \
            Image.open(tmp_path / 'w3d_hip_y.png') as hip:
        assert top.size == (1320, 363) and hip.size == (990, 440)


def test_a_turning_walk_draws_turned_soles_and_the_polygons_the_planner_checks():
    import math
    turn = plan_walk(GaitParams(), goal_x_m=0.0, goal_yaw_rad=math.pi / 2)
    instants = polygon_instants(turn)
    assert len(instants) == 2 * (3 + 3)   # the first three swings, and three of the turn
    for _, tk in instants:
        t = np.array([tk])
        s = turn.sample(t)
        corners = support_polygon(turn, tk)
        core = polygon_outside(turn, contact_points(turn, t, s.position), s.position,
                               s.zmp_x_m, s.zmp_y_m)[0]
        eq = ConvexHull(corners).equations
        drawn = np.max(eq[:, :2] @ [s.zmp_x_m[0], s.zmp_y_m[0]] + eq[:, 2])
        assert drawn == pytest.approx(core, abs=1e-12) and drawn < 0.0
    fig = top_view(turn, 'a quarter turn')
    try:
        prints = [p for p in fig.axes[0].patches if p.get_gid().startswith('footprint')]
        angles = sorted({round(p.get_angle(), 6) for p in prints})
        assert angles[0] == 0.0 and angles[-1] == pytest.approx(90.0)
        assert len(angles) > 3   # each share of the turn
    finally:
        plt.close(fig)
