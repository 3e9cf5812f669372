"""The offline tool ``biped_gait`` run as a user runs it: a process, files, exit codes."""

import csv
import json
import os
from pathlib import Path
import subprocess
import sys

from biped_gait_planner.cli.main import STEP_CHANNELS
from biped_gait_planner.core.legs import JOINT_NAMES
from biped_gait_planner.core.walk import CARTESIAN_CHANNELS, STOP_SETTLE_S
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def run(*args, cwd=None):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, '-m', 'biped_gait_planner.cli.main', *args],
                          capture_output=True, text=True, env=env, cwd=cwd or ROOT, timeout=300)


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
    t = table[:, 0]
    for time_s, x in zip((0.0, 0.15, 0.5, 0.9, 1.05), (0.0, 0.043353, 0.24, 0.456647, 0.5)):
        assert table[np.argmin(abs(t - time_s)), 1] == pytest.approx(x, abs=5e-7)


def test_walk_csv_columns_and_overrides(tmp_path):
    out = tmp_path / 'walk.csv'
    result = run('walk', '--out', str(out), '-p', 'walk.num_steps:=2', '-p', 'walk.method:=2',
                 '--rate', '100')
    assert result.returncode == 0, result.stderr
    header, table = _read(out)
    channels = list(CARTESIAN_CHANNELS) + list(JOINT_NAMES)
    assert header == ['t'] + [c + s for c in channels for s in ('', '_vel', '_acc')] + ['zmp_x']
    assert table[-1, 0] == pytest.approx(3 * 0.9 + 0.15 + STOP_SETTLE_S)
    assert table[-1, header.index('hip_x')] == pytest.approx(0.5)


@pytest.mark.parametrize('args, words', [
    (['walk', '--out', 'x.csv', '-p', 'step.length_m:=-1'], 'step.length_m = -1'),
    (['walk', '--out', 'x.csv', '-p', 'timing.apex_time_s:=2.0'], 'timing.apex_time_s = 2.0'),
    (['step', '--out', 'x.csv', '--rate', '200000'], '--rate = 200000'),
    (['step', '--out', 'x.csv', '-p', 'bogus'], 'name:=value'),
    (['walk', '--out', 'x.csv', '--params', 'missing.yaml'], '--params'),
    (['walk', '--out', '/nonexistent/dir/x.csv'], '--out'),
    (['walk'], 'required'),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, args, words):
    result = run(*args, cwd=tmp_path)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0] and 'Traceback' not in result.stderr


def test_optimize_prints_the_json_of_the_spec():
    result = run('optimize', '--params', 'config/table1.yaml')
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert set(data) == {'liftoff_offset_m', 'touchdown_offset_m', 'margin_m',
                         'initial_margin_m'}
    # the whole-walk margin (double support included) of the URDF's bodies: offsets alone
    # cannot make it positive (issue 11), they make it no worse
    assert data['initial_margin_m'] < 0.0
    assert data['margin_m'] >= data['initial_margin_m']


def test_figures_writes_the_paper_figures_and_the_animation(tmp_path):
    result = run('figures', '--out', str(tmp_path), '-p', 'walk.num_steps:=1')
    assert result.returncode == 0, result.stderr
    names = {p.name for p in tmp_path.iterdir()}
    assert {'fig11a_ankle_x.png', 'fig11b_ankle_z.png', 'fig11c_ankle_pitch.png',
            'fig12a_hip_x.png', 'fig12b_hip_z.png', 'walk_channels.png', 'walk_joints.png',
            'walk_zmp.png', 'walk.gif', 'walk_physics.png', 'walk_physics_offsets.png'} <= names
    assert (tmp_path / 'walk.gif').read_bytes()[:3] == b'GIF'
    # every file written is printed, the physics ones too (no mujoco warning)
    assert {Path(line).name for line in result.stdout.split()} == names
    assert 'no physics figures' not in result.stderr
    assert all((tmp_path / n).stat().st_size > 10000 for n in names if n.endswith('.png'))
