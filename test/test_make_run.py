"""
``make run`` says what it does (issue 13): the node's console for one short walk, read as a user.

``make run ARGS=...`` starts the node with config/table1.yaml and the extra parameters; the
test reads its console until the walk is done, then stops it with SIGINT as Ctrl-C would.
"""

import os
from pathlib import Path
import re
import signal
import subprocess
import threading

from harness.node import wait_for

ROOT = Path(__file__).resolve().parents[1]


def test_make_run_prints_the_walk_the_bag_and_how_to_stop(tmp_path, ros_env):
    bags = tmp_path / 'bags'
    args = f'-p walk.num_steps:=1 -p record.directory:={bags}'
    env = dict(ros_env)
    env.pop('RCUTILS_CONSOLE_OUTPUT_FORMAT', None)
    proc = subprocess.Popen(['make', '--no-print-directory', '-C', str(ROOT), 'run',
                             f'ARGS={args}'], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(iter(proc.stdout.readline, '')),
                              daemon=True)
    reader.start()
    try:
        assert wait_for(lambda: any('walk 1 done' in ln for ln in lines), 120.0), ''.join(lines)
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(timeout=60)
        reader.join(10)
    text = ''.join(lines)
    assert f'== make run: gait_planner with config/table1.yaml {args} (Ctrl-C to stop)' in text
    ready = next(ln for ln in lines if 'gait_planner ready' in ln)
    assert ready.startswith('[INFO] [gait_planner]: ')   # no raw stamp in the prefix
    assert 'streaming at 100 Hz on /gait_planner/setpoints' in ready
    assert f'recording each walk to {bags}' in ready and 'Ctrl-C to stop' in ready
    walk = next(ln for ln in lines if 'walk 1 (fresh)' in ln)
    assert re.search(r'1 steps, 3\.050 s from x = 0 to 0\.25 m, ZMP margin -?\d+\.\d mm', walk)
    assert re.search(r'first sample at \d\d:\d\d:\d\d\.\d{3}', walk), walk
    bag = re.search(r'walk 1: recording to (\S+)', text).group(1)
    assert Path(bag).parent == bags and Path(bag).is_dir()
    assert 'walk 1 done: standing at x = 0.250 m' in text
    # the bag closes (record.tail_s after the walk, or at Ctrl-C: SIGINT to the whole group)
    assert 'bag of walk 1 closed (' in text and 'Traceback' not in text, text
