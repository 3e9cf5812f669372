"""The offline tool ``biped_gait`` run as a user runs it: a process, files, exit codes."""

import argparse
import csv
import json
import math
import os
from pathlib import Path
import re
import subprocess
import sys

from biped_gait_planner.cli.main import build_parser, STEP_CHANNELS
from biped_gait_planner.core.assembly import STOP_SETTLE_S
from biped_gait_planner.core.legs import JOINT_NAMES
from biped_gait_planner.core.walk import CARTESIAN_CHANNELS
import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]


def _command(*args):
    return [sys.executable, '-m', 'biped_gait_planner.cli.main', *args]


ENV = dict(os.environ, PYTHONPATH=str(ROOT))


def run(*args, cwd=None):
    return subprocess.run(_command(*args), capture_output=True, text=True, env=ENV,
                          cwd=cwd or ROOT, timeout=300)


def _summary(result, path, rows):
    """Return the one line a successful step or walk prints; check its file and rows."""
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f'wrote {path}: {rows} rows, ')
    return lines[0]


def _read(path):
    with open(path) as stream:
        rows = list(csv.reader(stream))
    return rows[0], np.array(rows[1:], dtype=float)


def test_step_csv_columns_knots_and_rate(tmp_path):
    out = tmp_path / 'step.csv'
    result = run('step', '--out', str(out), '--params', 'config/table1.yaml', '--rate', '200')
    assert result.returncode == 0, result.stderr
    header, table = _read(out)
    assert header == ['t'] + [c + s for c in STEP_CHANNELS for s in ('', '_vel', '_acc')]
    assert table.shape[0] == 211 and table[-1, 0] == pytest.approx(1.05)
    assert 'one step of 1.050 s' in _summary(result, out, 211)
    t = table[:, 0]
    for time_s, x in zip((0.0, 0.15, 0.5, 0.9, 1.05), (0.0, 0.043353, 0.24, 0.456647, 0.5)):
        assert table[np.argmin(abs(t - time_s)), 1] == pytest.approx(x, abs=5e-7)


def test_walk_csv_columns_and_overrides(tmp_path):
    out = tmp_path / 'walk.csv'
    result = run('walk', '--out', str(out), '-p', 'walk.num_steps:=2', '-p', 'walk.method:=2',
                 '-p', 'walk.lateral:=false', '--rate', '100')   # 3D: test_lateral.py
    assert result.returncode == 0, result.stderr
    header, table = _read(out)
    channels = list(CARTESIAN_CHANNELS) + list(JOINT_NAMES)
    assert header == (['t'] + [c + s for c in channels for s in ('', '_vel', '_acc')]
                      + ['zmp_x'] + [f'{j}_effort' for j in JOINT_NAMES])
    assert table[-1, 0] == pytest.approx(3 * 0.9 + 0.15 + STOP_SETTLE_S)
    # Standing at the end the knees hold the weight: the efforts are the planned torques.
    efforts = table[:, header.index('left_hip_pitch_effort'):]
    assert np.abs(efforts).max() > 5.0
    np.testing.assert_allclose(efforts[-1, :3], efforts[-1, 3:], atol=1e-9)
    assert table[-1, header.index('hip_x')] == pytest.approx(0.5)
    line = _summary(result, out, len(table))
    assert f'2 steps, {table[-1, 0]:.3f} s, ZMP margin (+ inside) ' in line
    assert re.search(r'-?\d+\.\d mm single support, -?\d+\.\d mm double support, '
                     r'-?\d+\.\d mm smallest \(x and y\)$', line)


def test_walk_summary_of_the_knots_contact_has_sink_and_slip(tmp_path):
    from biped_gait_planner.core.params import GaitParams, PAPER_SCHEDULE
    from biped_gait_planner.core.planner import plan_walk
    out = tmp_path / 'walk.csv'
    # The paper's knots contact, with the paper's schedule (PAPER_SCHEDULE)
    result = run('walk', '--out', str(out), '-p', 'walk.num_steps:=1', '-p',
                 'walk.contact:=knots', '-p', 'timing.contact_overlap_s:=0', '-p',
                 'zmp.min_margin_m:=-0.005', '--rate', '100')
    line = _summary(result, out, len(_read(out)[1]))
    report = plan_walk(GaitParams().with_overrides(
        {'walk.num_steps': 1, 'walk.contact': 'knots', **PAPER_SCHEDULE})).contact_report
    assert report['max_sink_m'] > 0.0 and report['max_slip_m'] > 0.0
    assert line.endswith(f'knots contact: sink {1000 * report["max_sink_m"]:.1f} mm, slip '
                         f'{1000 * report["max_slip_m"]:.1f} mm')


@pytest.mark.parametrize('args, words', [
    (['walk', '--out', 'x.csv', '-p', 'step.length_m:=-1'], 'step.length_m = -1'),
    (['walk', '--out', 'x.csv', '-p', 'timing.apex_time_s:=2.0'], 'timing.apex_time_s = 2.0'),
    (['step', '--out', 'x.csv', '--rate', '200000'], '--rate = 200000'),
    (['step', '--out', 'x.csv', '-p', 'bogus'], 'name:=value'),
    (['walk', '--out', 'x.csv', '--params', 'missing.yaml'], '--params'),
    (['walk', '--out', '/nonexistent/dir/x.csv'], '--out'),
    (['walk'], 'required'),
    (['walk', '--out', 'x.csv', '--start', '0', '0', '0.5', '--goal', '1', '0', '0', '-p',
      'terrain.type:=stairs'], 'start_yaw_rad = 0.5: must be 0: the robot turns on level'),
    (['walk', '--out', 'x.csv', '--goal', '1', '0', '0.5', '-p', 'walk.lateral:=false'],
     "--goal = '1 0 0.5': Y and YAW must be 0 (walk.lateral is false"),
    (['walk', '--out', 'x.csv', '--start', 'nan', '0', '0'], '--start = '),
    (['walk', '--out', 'x.csv', '--goal', '1', '0.2', '0', '-p', 'walk.lateral:=false'],
     "--goal = '1 0.2 0': Y and YAW must be 0 (walk.lateral is false"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, args, words):
    result = run(*args, cwd=tmp_path)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0] and 'Traceback' not in result.stderr


def test_walk_from_start_to_goal_side_steps_to_the_goal(tmp_path):
    out = tmp_path / 'side.csv'
    result = run('walk', '--out', str(out), '--rate', '100', '--start', '0.5', '-0.1', '0',
                 '--goal', '1.5', '0.2', '0')
    assert result.returncode == 0, result.stderr
    line, = result.stdout.splitlines()
    assert line.startswith(f'wrote {out}: ')
    header, table = _read(out)
    first, last = dict(zip(header, table[0])), dict(zip(header, table[-1]))
    assert (first['hip_x'], first['hip_y']) == pytest.approx((0.5, -0.1), abs=1e-9)
    assert (last['hip_x'], last['hip_y']) == pytest.approx((1.5, 0.2), abs=1e-9)
    assert (last['left_ankle_y'], last['right_ankle_y']) == pytest.approx((0.26, 0.14), abs=1e-9)
    assert re.search(r'\d+ steps, ', line)


def test_optimize_prints_the_json_of_the_spec():
    result = run('optimize', '--params', 'config/table1.yaml', '--json')
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert set(data) == {'liftoff_offset_m', 'touchdown_offset_m', 'margin_m',
                         'initial_margin_m'}
    # the whole-walk margin (double support included) of the URDF's bodies: offsets alone
    # cannot make it positive (issue 11), they make it better (an infeasible trial walk
    # counts with its margin, not as unplannable)
    assert math.isfinite(data['initial_margin_m']) and data['initial_margin_m'] < 0.0
    assert data['margin_m'] > data['initial_margin_m']


def test_optimize_prints_a_params_yaml_that_walk_accepts(tmp_path):
    params = tmp_path / 'offsets.yaml'
    result = run('optimize', '--params', 'config/table1.yaml', '--out', str(params))
    assert result.returncode == 0, result.stderr
    assert params.read_text() == result.stdout
    values = yaml.safe_load(result.stdout)['gait_planner']['ros__parameters']
    assert values['hip.mode'] == 'offsets' and values['walk.lateral'] is False  # sagittal
    x_sd, x_ed = values['hip.liftoff_offset_m'], values['hip.touchdown_offset_m']
    assert 0.0 < x_sd < 0.125 and 0.0 < x_ed < 0.125 and (x_sd, x_ed) != (0.10, 0.11)
    comments = dict(re.findall(r'^# (\w+): (-?[\d.]+)', result.stdout, re.M))
    margin = float(comments['margin_m'])
    assert float(comments['initial_margin_m']) < margin
    # the walk of that file is the walk of those offsets, and has the margin reported
    walks = {}
    for name, args in (('file', ['--params', str(params)]),
                       ('given', ['-p', f'hip.liftoff_offset_m:={x_sd!r}', '-p',
                                  f'hip.touchdown_offset_m:={x_ed!r}', '-p', 'hip.mode:=offsets',
                                  '-p', 'walk.allow_infeasible:=true', '-p',
                                  'walk.lateral:=false'])):
        out = tmp_path / f'{name}.csv'
        walk = run('walk', '--out', str(out), '--rate', '200', *args)
        walks[name] = (_read(out)[1], _summary(walk, out, len(_read(out)[1])))
    assert np.array_equal(walks['file'][0], walks['given'][0])
    figures = [float(v) for v in re.findall(r'(-?\d+\.\d) mm \w+ support', walks['file'][1])]
    assert min(figures) == pytest.approx(1000 * margin, abs=0.5)


def _png_size(path):
    """Return (width, height) of a PNG file from its IHDR chunk."""
    data = path.read_bytes()
    assert data[:8] == b'\x89PNG\r\n\x1a\n'
    return int.from_bytes(data[16:20], 'big'), int.from_bytes(data[20:24], 'big')


def test_figures_writes_the_paper_figures_and_the_animation(tmp_path):
    # walk.lateral on: the paper's and the physics figures stay sagittal, the 3D ones are 3D
    proc = subprocess.Popen(_command('figures', '--out', str(tmp_path), '-p',
                                     'walk.num_steps:=1', '-p', 'walk.lateral:=true'),
                            stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=ENV, cwd=ROOT)
    try:
        # progress: each file is named as soon as it is written, while the rest are made
        first = proc.stdout.readline().strip()
        assert Path(first).name == 'fig11a_ankle_x.png' and Path(first).stat().st_size > 0
        assert proc.poll() is None and not (tmp_path / 'walk_physics.png').exists()
        rest, stderr = proc.communicate(timeout=300)
    finally:
        proc.kill()
        proc.wait()
    result = subprocess.CompletedProcess(proc.args, proc.returncode, first + '\n' + rest,
                                         stderr)
    assert result.returncode == 0, result.stderr
    names = {p.name for p in tmp_path.iterdir()}
    assert {'fig11a_ankle_x.png', 'fig11b_ankle_z.png', 'fig11c_ankle_pitch.png',
            'fig12a_hip_x.png', 'fig12b_hip_z.png', 'walk_channels.png', 'walk_joints.png',
            'walk_zmp.png', 'walk.gif', 'walk_physics.png', 'walk_physics_offsets.png',
            'walk3d_top.png', 'walk3d_hip_y.png', 'walk3d_front.gif', 'walk3d_stairs_top.png',
            'walk3d_stairs_hip_y.png', 'walk3d_side_top.png', 'walk3d_side_hip_y.png',
            'walk3d_turn_top.png', 'walk3d_turn_hip_y.png'} <= names
    assert (tmp_path / 'walk.gif').read_bytes()[:3] == b'GIF'
    assert (tmp_path / 'walk3d_front.gif').read_bytes()[:3] == b'GIF'
    assert 'no 3D figures' not in result.stderr
    for name, size in (('walk3d_top.png', (1320, 363)), ('walk3d_hip_y.png', (990, 440)),
                       ('walk3d_stairs_top.png', (1320, 363))):
        assert _png_size(tmp_path / name) == size
    # every file written is printed, the physics ones too (no mujoco warning)
    assert {Path(line).name for line in result.stdout.split()} == names
    assert 'no physics figures' not in result.stderr
    assert all((tmp_path / n).stat().st_size > 10000 for n in names if n.endswith('.png'))


def test_simulate_says_when_it_starts_and_what_came_out():
    result = run('simulate', '-p', 'walk.num_steps:=1')
    assert result.returncode == 0, result.stderr
    start = result.stderr.splitlines()[0]
    # the default walk is the 3D one: 0.6 s of lateral lead-in before the first step
    assert start.startswith('biped_gait: simulating the walk in MuJoCo (1 step, 3.050 s, ZMP '
                            'margin (+ inside) ')
    assert result.stdout.startswith('walked in 3D: ')


def _damaged_bags(tmp_path):
    """Return a closed bag whose storage file is cut, and one without metadata.yaml."""
    from biped_gait_planner.bag.qos import QosSpec
    from biped_gait_planner.bag.recorder import BagRecorder
    from rosbags.typesys import get_typestore, Stores
    types = get_typestore(Stores.ROS2_JAZZY).types
    rec = BagRecorder(tmp_path / 'bags', custom_data={'note': 'damaged'})
    rec.add_topic('/a', 'std_msgs/msg/String', QosSpec())
    for k in range(100):
        rec.write('/a', 1000 + k, types['std_msgs/msg/String'](f'message {k}'))
    rec.close()
    (storage,) = rec.path.glob('*.mcap')
    data = storage.read_bytes()
    storage.write_bytes(data[:len(data) // 2])
    unclosed = tmp_path / 'unclosed'
    unclosed.mkdir()
    (unclosed / storage.name).write_bytes(data[:len(data) // 2])
    return rec.path, unclosed


def test_verify_of_a_damaged_bag_says_to_run_recover(tmp_path):
    """Each damaged bag is a FAIL line (exit 1) that names the recover command for it."""
    bags = _damaged_bags(tmp_path)
    result = run('verify', *map(str, bags))
    assert result.returncode == 1 and result.stderr == '', result
    lines = result.stdout.splitlines()
    assert len(lines) == len(bags)
    for line, bag in zip(lines, bags):
        assert line.startswith(f'FAIL {bag}: ')
        assert line.endswith(f'salvage its complete messages with "biped_gait recover {bag}"')


def test_every_option_has_help_text():
    parser = build_parser()
    (commands,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    assert commands.help
    helps = {choice.dest: choice.help for choice in commands._choices_actions}
    assert set(helps) == set(commands.choices) and all(helps.values())
    for name, sub in commands.choices.items():
        for action in sub._actions:
            assert action.help and action.help.strip(), (name, action.dest)


@pytest.mark.parametrize('name', ['terrain.foothold_heights_m', 'terrain.foothold_slopes_rad'])
def test_rough_terrain_asks_for_the_count_the_walk_needs(tmp_path, name):
    out = str(tmp_path / 'walk.csv')
    rough = ['--out', out, '-p', 'terrain.type:=rough', '--rate', '100']
    result = run('walk', *rough, '-p', f'{name}:=[0.0, 0.01, 0.0]')
    assert result.returncode == 2
    (line,) = result.stderr.strip().splitlines()
    assert f'{name} = [0.0, 0.01, 0.0]: has 3 values, the walk needs 6, one per foothold' in line
    # exactly that count then plans the walk of 6 steps
    result = run('walk', *rough, '-p', f'{name}:=[0.0, 0.01, 0.0, 0.0, 0.01, 0.0]')
    assert '6 steps' in _summary(result, out, len(_read(out)[1]))


def test_a_box_at_the_feet_names_the_foothold_and_the_distance(tmp_path):
    out = str(tmp_path / 'walk.csv')
    result = run('walk', '--out', out, '-p', 'terrain.type:=obstacles', '-p',
                 'terrain.obstacles_m:=[0.09, 0.05, 0.03]')
    assert result.returncode == 2
    (line,) = result.stderr.strip().splitlines()
    assert 'foothold 0 (the feet standing) at 0.000 m (the foot from -0.080 to 0.080 m) is ' \
           '0.010 m from the box at 0.090 m' in line
    assert 'terrain.clearance_m = 0.02' in line
    # 0.04 m from the toe (at 0.08 m) is far enough
    result = run('walk', '--out', out, '-p', 'terrain.type:=obstacles', '-p',
                 'terrain.obstacles_m:=[0.12, 0.05, 0.03]', '--rate', '100')
    _summary(result, out, len(_read(out)[1]))
