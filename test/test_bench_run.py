"""bench/run.py runs every bench_*.py module, merges their figures and keeps the previous run."""

import json
from pathlib import Path
import shutil
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[1]

FAST = """
import os


def run():
    return {'plan_ms': float(os.environ['FAKE_PLAN_MS']), 'steps': 10,
            'nested': {'sample_ms': 2.5},
            'discovery_range': os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']}
"""
BROKEN = """
def run():
    raise RuntimeError('bench exploded')
"""


def _run(bench_dir, plan_ms, *args):
    env = {'PATH': '/usr/bin:/bin', 'FAKE_PLAN_MS': str(plan_ms),
           'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}
    return subprocess.run([sys.executable, str(bench_dir / 'run.py'), *args],
                          capture_output=True, text=True, env=env, timeout=120)


def test_merges_modules_keeps_previous_and_compares(tmp_path):
    bench = tmp_path / 'bench'
    bench.mkdir()
    shutil.copy(ROOT / 'bench' / 'run.py', bench / 'run.py')
    (bench / 'bench_fast.py').write_text(FAST)
    (bench / 'helper.py').write_text('def run():\n    raise AssertionError("not a bench")\n')

    first = _run(bench, 4.0)
    assert first.returncode == 0, first.stderr
    doc = json.loads(first.stdout)
    assert doc == json.loads((bench / 'results.json').read_text())
    fast = doc['results']['fast']
    assert fast['plan_ms'] == 4.0 and fast['steps'] == 10 and fast['nested.sample_ms'] == 2.5
    # DDS stays local whatever the caller set.
    assert fast['discovery_range'] == 'LOCALHOST'
    assert doc['modules'] == ['fast'] and doc['errors'] == {}
    assert doc['previous']['results'] == {}

    (bench / 'bench_broken.py').write_text(BROKEN)
    second = _run(bench, 6.0)
    assert second.returncode == 1
    doc2 = json.loads((bench / 'results.json').read_text())
    assert doc2['modules'] == ['broken', 'fast']
    assert 'bench exploded' in doc2['errors']['broken']
    assert doc2['previous']['results']['fast']['plan_ms'] == 4.0
    assert doc2['previous']['timestamp'] == doc['timestamp']
    row = doc2['comparison']['fast']['plan_ms']
    assert row == {'previous': 4.0, 'current': 6.0, 'ratio': 1.5}

    (bench / 'bench_broken.py').write_text(FAST)  # mended: both run and have figures
    assert _run(bench, 7.0).returncode == 0
    only = _run(bench, 5.0, '--only', 'fast')
    assert only.returncode == 0, only.stderr
    doc3 = json.loads(only.stdout)
    assert doc3['modules'] == ['fast'] and doc3['carried_over'] == ['broken']
    # The module not run keeps its last figures; the one run has its new ones.
    assert doc3['results']['broken']['plan_ms'] == 7.0
    assert doc3['results']['fast']['plan_ms'] == 5.0
    assert doc3['comparison']['fast']['plan_ms']['ratio'] == round(5.0 / 7.0, 4)
    missing = _run(bench, 5.0, '--only', 'nope')
    assert missing.returncode != 0 and 'nope' in missing.stderr


GOALS = """
import os


def run():
    return {'p50_ms': float(os.environ['FAKE_PLAN_MS']), 'refused': 0, 'label': 'x',
            'goals': {'p50_ms': '<= 5', 'refused': '== 0', 'label': '== 1',
                      'missing_ms': '<= 1'},
            'headline': ['p50_ms', 'refused']}
"""
BAD_GOAL = """
def run():
    return {'x_ms': 1.0, 'goals': {'x_ms': 'about 5'}}
"""


def test_headline_first_and_goals_judged_against_one_run(tmp_path):
    bench = tmp_path / 'bench'
    bench.mkdir()
    shutil.copy(ROOT / 'bench' / 'run.py', bench / 'run.py')
    (bench / 'bench_fast.py').write_text(FAST)
    (bench / 'bench_plan.py').write_text(GOALS)

    first = _run(bench, 4.0)
    assert first.returncode == 0, first.stderr
    doc = json.loads(first.stdout)
    assert list(doc)[:2] == ['headline', 'goals']
    assert doc['headline'] == {'p50_ms': 4.0, 'refused': 0}
    assert list(doc['figures'])[:2] == ['p50_ms', 'refused']
    assert doc['goals'] == {
        'p50_ms': {'goal': '<= 5', 'value': 4.0, 'met': True},
        'refused': {'goal': '== 0', 'value': 0, 'met': True},
        'label': {'goal': '== 1', 'value': 'x', 'met': None},  # not a number
        'missing_ms': {'goal': '<= 1', 'value': None, 'met': None},
    }
    # goals and headline are not figures
    assert not any(key.startswith(('goals', 'headline')) for key in doc['results']['plan'])

    second = _run(bench, 6.0)
    assert json.loads(second.stdout)['goals']['p50_ms'] == {'goal': '<= 5', 'value': 6.0,
                                                            'met': False}
    # --only: a module not run keeps its headline and goals, judged on its last figures.
    only = json.loads(_run(bench, 1.0, '--only', 'fast').stdout)
    assert only['carried_over'] == ['plan']
    assert only['headline'] == {'p50_ms': 6.0, 'refused': 0}
    assert only['goals']['p50_ms']['met'] is False

    (bench / 'bench_plan.py').write_text(BAD_GOAL)
    bad = _run(bench, 1.0)
    assert bad.returncode == 1
    assert "goal 'about 5'" in json.loads(bad.stdout)['errors']['plan']


def _benchlib():
    sys.path.insert(0, str(ROOT / 'bench'))
    try:
        import benchlib
    finally:
        sys.path.remove(str(ROOT / 'bench'))
    return benchlib


def test_grid_figures_count_lost_and_late_samples_against_the_due_grid():
    period = 1_000_000
    phase = 123_456
    t0 = 10_000 * period  # the window: grid points 10000 .. 10099 (100 due)
    t1 = t0 + 100 * period
    lag = dict.fromkeys(range(-5, 105), 300_000)
    lag[10] = 2_500_000      # late: received, not on time
    lag[11] = 1_000_000      # exactly 1 ms: on time
    lost = {20, 21, 99}
    rows = [(t0 + phase + k * period, lag[k]) for k in range(-5, 105) if k not in lost]
    rows.append((t0 + phase + 30 * period, 5_000_000))   # a duplicate, received later
    rows.append((t0 + phase + 40 * period + 7, 0))       # off the grid
    planned = [p for p, _ in rows]
    at = [p + d for p, d in rows]
    out = _benchlib().grid_figures(planned, at, period, t0 + phase, t1 + phase)
    assert out['due'] == 100
    assert out['received'] == 97 and out['never_received'] == 3
    assert out['on_time_ratio'] == 96 / 100
    assert out['duplicates'] == 1 and out['off_grid'] == 1
    assert out['p50_lag_ms'] == 0.3 and out['max_lag_ms'] == 2.5
    # A window shifted by half a period: the due points are still 100, counted from the grid.
    half = _benchlib().grid_figures(planned, at, period, t0 + phase - period // 2,
                                    t1 + phase - period // 2)
    assert half['due'] == 100 and half['never_received'] == 3


def test_plan_figures_count_refusals_by_reason_and_busy_apart():
    sys.path.insert(0, str(ROOT / 'bench'))
    try:
        import bench_plan
    finally:
        sys.path.remove(str(ROOT / 'bench'))
    rows = [{'i': i, 'kind': 'rest' if i % 3 == 0 else 'takeover', 'distance_m': 1.0,
             'after_param': i == 4, 'ms': float(10 + i), 'reason': None} for i in range(9)]
    rows += [{'i': 9, 'kind': 'takeover', 'distance_m': 2.0, 'after_param': False, 'ms': None,
              'reason': 'busy: another request is waiting'},
             {'i': 10, 'kind': 'rest', 'distance_m': 0.5, 'after_param': False, 'ms': None,
              'reason': 'step 2: too short'},
             {'i': 11, 'kind': 'rest', 'distance_m': 0.5, 'after_param': False, 'ms': None,
              'reason': 'step 2: too short'}]
    out = bench_plan.figures(rows, 'x')
    assert out['x_requests'] == 12 and out['x_n'] == 9
    assert out['x_p50_ms'] == 14.0 and out['x_max_ms'] == 18.0
    assert out['x_rest_n'] == 3 and out['x_rest_p50_ms'] == 13.0   # requests 0, 3, 6
    assert out['x_after_param_n'] == 1 and out['x_after_param_p50_ms'] == 14.0
    assert out['x_refused'] == 3 and out['x_refused_busy'] == 1
    assert out['x_refusals'] == ['2 x step 2: too short',
                                 '1 x busy: another request is waiting']
    assert out['x_slowest'][0].startswith('18.0 ms: request 8, takeover')
    assert len(out['x_slowest']) == 5
