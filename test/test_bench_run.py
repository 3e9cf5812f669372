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
