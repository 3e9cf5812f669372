"""
The node's command line (issue 13): ``--help`` starts nothing; a bad start is one line, exit 2.

Each case runs the installed ``gait_planner`` as a process in an empty folder (where a started
node would create its bag folder) and reads its exit status, stdout and stderr.
"""

from pathlib import Path
import subprocess
import sys

from biped_gait_planner.core.params import NODE_ONLY_SPECS, PARAMETER_SPECS
from biped_gait_planner.paramdoc import parameter_rows
import pytest

NODE = Path(sys.executable).with_name('gait_planner')


def _run(args, cwd, env, timeout=120):
    return subprocess.run([str(NODE), *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout)


def test_help_prints_usage_and_every_parameter_and_starts_nothing(tmp_path, ros_env):
    out = _run(['--help'], tmp_path, ros_env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith('usage: gait_planner')
    rows = parameter_rows()
    assert [row[0] for row in rows] == [spec.name for spec in PARAMETER_SPECS] + list(
        NODE_ONLY_SPECS)
    for name, _, default, unit, rule, _ in rows:
        line = next(x for x in out.stdout.splitlines() if x.split()[:1] == [name])
        assert f' {default}' in line and f'; {rule}: ' in line, line
    assert 'stream.rate_hz' in out.stdout and '100.0 Hz; >= 1 and <= 1000' in out.stdout
    assert list(tmp_path.iterdir()) == [tmp_path / 'ros_log']  # no bag folder: nothing ran
    assert out.stderr == ''


@pytest.mark.parametrize('content, expected', [
    ('gait_planner:\n  ros__parameters:\n    stream.rate_hz: [1,\n', 'not valid YAML at line'),
    ('gait_planner: [1, 2]\n', 'not a ROS params file'),
    (None, 'no such file'),
])
def test_a_bad_params_file_is_one_line_naming_the_file(tmp_path, ros_env, content, expected):
    path = tmp_path / 'params.yaml'
    if content is not None:
        path.write_text(content)
    out = _run(['--ros-args', '--params-file', str(path)], tmp_path, ros_env)
    assert out.returncode == 2
    lines = out.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f'gait_planner: --params-file {path}: ')
    assert expected in lines[0], lines[0]
    assert 'Traceback' not in out.stderr


@pytest.mark.parametrize('override, expected', [
    ('stream.rate_hz:=5000.0', 'stream.rate_hz = 5000.0: must be >= 1 and <= 1000'),
    ('stream.rate_hz:=abc', "stream.rate_hz = 'abc': must be a number"),
    ('walk.method:=5', 'walk.method = 5: must be one of 1, 2, 3'),
    ('timing.step_period_s:=-1.0', 'timing.step_period_s = -1.0: must be > 0'),
    ('record.max_bag_bytes:=-1', 'record.max_bag_bytes = -1: must be an integer in'),
    ('no.such_parameter:=1', 'no.such_parameter = 1: unknown parameter'),
])
def test_a_bad_parameter_is_one_line_naming_it(tmp_path, ros_env, override, expected):
    out = _run(['--ros-args', '-p', override, '-p', 'record.enabled:=false'], tmp_path, ros_env)
    assert out.returncode == 2
    lines = out.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f'gait_planner: {expected}'), out.stderr


def test_zmp_tolerance_of_the_second_release_is_read_as_min_margin_with_one_warn(
        tmp_path, ros_env):
    """A params file or -p that still has zmp.tolerance_m starts, read as -min_margin."""
    import signal
    from harness.node import start_node, wait_for
    log = tmp_path / 'node.log'
    # The paper's schedule needs the ZMP allowed outside: planned only if 0.005 becomes -0.005.
    proc = start_node(ros_env, {'zmp.tolerance_m': 0.005, 'timing.contact_overlap_s': 0.0,
                                'walk.lateral': False, 'walk.num_steps': 1,
                                'record.enabled': False}, log)
    try:
        assert wait_for(lambda: 'walk 1 (fresh)' in log.read_text() or proc.poll() is not None,
                        90.0), log.read_text()[-2000:]
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)
    text = log.read_text()
    assert 'walk 1 (fresh): 1 steps' in text, text[-2000:]
    notes = [line for line in text.splitlines() if 'zmp.tolerance_m is replaced' in line]
    assert len(notes) == 1 and '[WARN]' in notes[0], notes
    assert 'zmp.tolerance_m = 0.005 is read as zmp.min_margin_m = -0.005' in notes[0]
