"""
Benchmark of a ``~/cmd_vel`` change: how soon the stream walks it, seen from another process.

``run()`` starts a node (3D, 250 Hz, not recording) and, from this process, publishes twists
at 20 Hz as a teleop does: 0.15 m/s straight, then CHANGES changes of the turn rate (+-0.3
rad/s, alternately) at random times, each held HOLD_S. Figures:

- ``cmd_vel_change_to_step_*_ms`` (p50, p99, max, ``_n``): from the twist that changed the
  command (the time it was published) to the first sample of the step walking it. Which walk
  walks the new command, and its first stamp, are read from the node's log line of that walk
  (the stream itself does not say which command a sample follows); the time is when the
  probe received that sample;
- ``cmd_vel_change_within_one_step_ratio``: the share of changes walked within one step period
  (``timing.step_period_s``, ``cmd_vel_step_period_ms``): one plan a step gives 0, the
  baseline;
- ``cmd_vel_takeover_lag_*_ms`` (p50, p99, max) and ``cmd_vel_takeover_late``: the lag (receive
  time - stamp) of the takeover samples (the first sample of each new walk) at a raw
  subscriber in a process of its own (``bench/probe.py``), and how many came more than 1 ms
  after their stamp; ``cmd_vel_stream_lag_*_ms`` and ``cmd_vel_stream_late_ratio`` the same of
  every sample, the baseline.

Run: ``.venv/bin/python bench/bench_cmd_vel.py`` (prints JSON).
"""

import json
from pathlib import Path
import random
import re
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / 'bench'))

NODE = '/gait_planner'
PROBE = ROOT / 'bench' / 'probe.py'
RATE_HZ = 250.0
CHANGES = 16
HOLD_S = 2.6
TWIST_HZ = 20.0
SEED = 1
GOALS = {'cmd_vel_takeover_late': '<= 0', 'cmd_vel_takeover_lag_p99_ms': '<= 1'}
#: The node's log line of a velocity walk: its command and its first stamp.
WALK_LINE = re.compile(r'velocity walk: \(vx, vy, wz\) = \(([^)]*)\), .*?\(stamp (\d+)\)')


def _teleop(client, commands, stop):
    """Publish the latest of ``commands`` (a one-item list) at TWIST_HZ until ``stop``."""
    from geometry_msgs.msg import Twist
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    pub = client.node.create_publisher(Twist, f'{NODE}/cmd_vel', QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE))
    while not stop.is_set():
        msg = Twist()
        msg.linear.x, msg.linear.y, msg.angular.z = commands[0]
        pub.publish(msg)
        time.sleep(1.0 / TWIST_HZ)


def _drive(env, tmp):
    """Run the node, the teleop and the probe; return (changes, the probe's JSON, log text)."""
    from harness.node import Client, start_node, stop_node, wait_for
    proc = start_node(env, {'stream.rate_hz': RATE_HZ, 'walk.plan_on_startup': 'false',
                            'record.enabled': 'false',
                            'record.directory': str(Path(tmp) / 'bags')},
                      Path(tmp) / 'node.log')
    client = Client(env, 'bench_cmd_vel')
    changes = []
    stop = threading.Event()
    window_s = 4.0 + CHANGES * (1.0 + HOLD_S)
    probe = None
    try:
        assert wait_for(lambda: client.node.count_subscribers(f'{NODE}/cmd_vel') > 0, 30.0)
        probe = subprocess.Popen([sys.executable, str(PROBE), 'stream', f'{NODE}/setpoints',
                                  str(RATE_HZ), str(window_s)], env=env,
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        commands = [(0.15, 0.0, 0.0)]
        teleop = threading.Thread(target=_teleop, args=(client, commands, stop), daemon=True)
        teleop.start()
        time.sleep(4.0)   # walking straight
        rng = random.Random(SEED)
        for i in range(CHANGES):
            time.sleep(rng.uniform(0.0, 1.0))
            wz = 0.3 if i % 2 == 0 else -0.3
            commands[0] = (0.15, 0.0, wz)
            changes.append((time.time_ns(), wz))
            time.sleep(HOLD_S)
        commands[0] = (0.0, 0.0, 0.0)
        time.sleep(3.0)
        stop.set()
        teleop.join(5.0)
        out, err = probe.communicate(timeout=window_s + 60.0)
        if probe.returncode != 0:
            raise RuntimeError(f'probe failed ({probe.returncode}): {err[-2000:]}')
    finally:
        if probe is not None and probe.poll() is None:
            probe.kill()
        stop_node(proc, client)
    return changes, json.loads(out.strip().splitlines()[-1]), (Path(tmp) / 'node.log').read_text()


def run() -> dict:
    """Measure the changes; return the flat results dict."""
    from biped_gait_planner.core.params import GaitParams
    from benchlib import isolated_env
    with tempfile.TemporaryDirectory() as tmp:
        changes, probed, log = _drive(isolated_env(tmp), tmp)
    walks = [(tuple(float(v) for v in m.group(1).split(', ')), int(m.group(2)))
             for m in WALK_LINE.finditer(log)]
    arrival = dict(reversed(list(zip(probed['planned_ns'], probed['at_ns']))))   # first arrival
    to_step = []
    for at_ns, wz in changes:
        later = [stamp for command, stamp in walks if stamp > at_ns and command[2] == wz]
        if later and min(later) in arrival:   # when the probe received that first sample
            to_step.append((arrival[min(later)] - at_ns) * 1e-6)
    starts = sorted({stamp for _, stamp in walks})
    lags = [(arrival[s] - s) * 1e-6 for s in starts if s in arrival]
    every = [(at - stamp) * 1e-6 for stamp, at in arrival.items()]   # the baseline
    period_ms = GaitParams().timing.step_period_s * 1e3
    out = {'cmd_vel_step_period_ms': period_ms, 'cmd_vel_change_to_step_n': len(to_step),
           'cmd_vel_changes': len(changes), 'cmd_vel_takeover_lag_n': len(lags)}
    for key, values in (('cmd_vel_change_to_step', to_step), ('cmd_vel_takeover_lag', lags),
                        ('cmd_vel_stream_lag', every)):
        for name, q in (('p50', 50), ('p99', 99), ('max', 100)):
            out[f'{key}_{name}_ms'] = float(np.percentile(values, q)) if values else None
    out['cmd_vel_change_within_one_step_ratio'] = (
        sum(v <= period_ms for v in to_step) / len(to_step) if to_step else None)
    out['cmd_vel_takeover_late'] = sum(v > 1.0 for v in lags)
    out['cmd_vel_stream_late_ratio'] = sum(v > 1.0 for v in every) / len(every) if every else None
    out['goals'] = dict(GOALS)
    return out


if __name__ == '__main__':
    print(json.dumps(run(), indent=2))
