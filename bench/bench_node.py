"""
Benchmark of the gait_planner node's stream, plan service and recording (issues 3 and 6).

``run()`` returns a flat dict (units in the key names). Each measurement starts its own node
process (isolated ROS domain, LOCALHOST discovery, temporary log and bag folders):

- stream at 100, 500, 1000 Hz: achieved rate and skipped samples from a subscriber in this
  process (stamps on the grid), lateness p50/p99/max from the node's own counters
  (publish time minus deadline, on /diagnostics);
- a plain rclpy timer at the same rates in another process: callbacks against the timer's own
  grid (its phase estimated from the callbacks), missed ticks apart, the widest gap;
- 1 kHz with both cores busy (a CPU hog this bench starts and stops), with and without
  ``stream.realtime_priority``, and the timer under the same load;
- ``~/plan`` latency p50/p99 for 10- and 100-step walks, from this process through one
  persistent client (as a user's node calls it; 0.3 s between requests);
- recording at 1 kHz: CPU of one node process in alternating 7.5 s windows without and with
  recording (``record.enabled`` applies to the next plan), each once the new walk's plan
  topics and bag are written (steady state); the median of the on/off ratios, and drops.

Run: ``.venv/bin/python bench/bench_node.py`` (prints JSON).
"""

import contextlib
import json
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / 'bench'))

WINDOW_S = 3.0
# Loaded runs: long enough for the node's last-10-s lateness figures to cover the load only.
LOADED_WINDOW_S = 10.5
#: Recording cost: on-windows (between off-windows), their length and the wait before each.
RECORD_PAIRS = 5
RECORD_RATE_HZ = 1000.0
#: Settle + window > the node's 10 s lateness window: the p99 excludes the plan itself.
RECORD_WINDOW_S = 7.5
RECORD_SETTLE_S = 3.0
NODE = '/gait_planner'

TIMER_SCRIPT = r"""
import json, sys, time
import rclpy
rate = float(sys.argv[1]); duration = float(sys.argv[2])
rclpy.init()
node = rclpy.create_node('bench_timer')
times = []
node.create_timer(1.0 / rate, lambda: times.append(time.monotonic_ns()))
end = time.monotonic() + duration + 0.5
while time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.01)
import numpy as np
t = np.array([x for x in times if x >= times[0] + 500_000_000], dtype=float)
t -= t[0]
period = 1e9 / rate
# The timer's grid: its callbacks cluster at one phase of the period, which starts after the
# widest gap between their phases (the first callback may itself be late: a grid through it
# would put on-time callbacks a whole period late). Each callback is measured against the
# latest slot at or before it (rcl skips the slots it missed); empty slots are counted apart.
phase = np.sort(np.mod(t, period))
gaps = np.diff(np.concatenate([phase, [phase[0] + period]]))
start = phase[(int(np.argmax(gaps)) + 1) % len(phase)]
slot = np.floor((t - start) / period + 1e-9)
late = t - (start + slot * period)
slots = int(slot[-1] - slot[0]) + 1
print(json.dumps({'count': len(t), 'slots': slots, 'missed': slots - len(np.unique(slot)),
                  'span_s': t[-1] / 1e9, 'late_ns': late.tolist(),
                  'max_gap_ns': float(np.diff(t).max())}))
"""


def _env(tmp):
    from benchlib import isolated_env
    return isolated_env(tmp, domains=(101, 200))


def _cpu_s(pid):
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def _task_cpu_s(pid, comm):
    """Return {tid: CPU seconds (schedstat, ns resolution)} of the threads named ``comm``."""
    out = {}
    for task in Path(f'/proc/{pid}/task').iterdir():
        try:
            if (task / 'comm').read_text().strip() == comm:
                out[task.name] = int((task / 'schedstat').read_text().split()[0]) * 1e-9
        except (OSError, ValueError, IndexError):
            continue  # ended meanwhile
    return out


@contextlib.contextmanager
def _streaming_node(rate, rt=0):
    """
    Start a node streaming at ``rate`` (40-step walks, not recording) and a client of it.

    Yields ``(proc, client, cart, diags, tmp)``: the process, the client node, the received
    setpoints and /diagnostics (lists that grow), and the run's temporary folder.
    """
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState
    from harness.node import Client, start_node, wait_for
    with tempfile.TemporaryDirectory() as tmp:
        env = _env(tmp)
        settings = {'stream.rate_hz': float(rate), 'walk.num_steps': 40,
                    'record.enabled': 'false', 'record.directory': str(Path(tmp) / 'bags'),
                    'stream.realtime_priority': rt}
        proc = start_node(env, settings, Path(tmp) / 'node.log')
        client = Client(env, 'bench_client')
        try:
            cart = client.subscribe(JointState, f'{NODE}/setpoints', 2000)
            diags = client.subscribe(DiagnosticArray, '/diagnostics', 100)
            if not wait_for(lambda: len(cart) > rate, 30.0):
                raise RuntimeError('node did not stream: '
                                   + (Path(tmp) / 'node.log').read_text()[-2000:])
            yield proc, client, cart, diags, tmp
        finally:
            client.close()
            proc.terminate()
            proc.wait(20)


def _node_run(rate, rt=0, load=False, window_s=WINDOW_S):
    from harness.node import stamp_ns, wait_for
    out = {}
    hog = None
    with _streaming_node(rate, rt=rt) as (proc, client, cart, diags, _):
        try:
            if load:
                from harness.reliability import Hog
                hog = Hog(window_s + 6, processes=2)
                time.sleep(0.5)
            base_diag = _diag_values(diags, wait_for)
            n0 = len(cart)
            t0 = time.monotonic()
            time.sleep(window_s)
            t1 = time.monotonic()
            window = list(cart[n0:])
            diag = _diag_values(diags, wait_for)
        finally:
            if hog is not None:
                hog.stop()
    stamps = np.array([stamp_ns(m) for m in window], dtype=np.int64)
    d = np.diff(stamps)
    period = int(round(1e9 / rate))
    span_s = (stamps[-1] - stamps[0]) * 1e-9
    out['achieved_ratio'] = (len(stamps) - 1) / (span_s * rate)
    out['received_ratio'] = len(stamps) / ((t1 - t0) * rate)
    out['skipped'] = int(np.sum(np.maximum(d // period - 1, 0)))
    out['duplicates'] = int(np.sum(d <= 0))
    # The node's lateness figures: over its last 10 s when the window is that long (the loaded
    # runs: load only), else since it started.
    recent = 'recent_' if window_s >= float(diag['recent_window_s']) else ''
    out['p50_late_ms'] = float(diag[f'{recent}p50_lateness_ms'])
    out['p99_late_ms'] = float(diag[f'{recent}p99_lateness_ms'])
    out['max_late_ms'] = float(diag[f'{recent}max_lateness_ms'])
    out['late_samples'] = int(diag['late_samples']) - int(base_diag['late_samples'])
    out['rt_fifo'] = diag['realtime_policy_fifo'] == 'True'
    return out


def _diag_values(box, wait_for):
    n = len(box)
    wait_for(lambda: len(box) > n, 3.0)
    return {kv.key: kv.value for kv in box[-1].status[0].values}


def _plan_latency(client):
    """Time ~/plan as a user's node does: one persistent client, one request at a time."""
    from nav_msgs.srv import GetPlan
    from harness.reliability import Services
    services = Services(client)
    out = {}
    for steps, calls in ((10, 20), (100, 6)):
        services.set_parameter('walk.num_steps', steps)
        times = []
        for _ in range(calls):
            req = GetPlan.Request()  # start == goal: walk.num_steps steps from the state
            res, seconds = services.call(GetPlan, 'plan', req, timeout=60.0)
            times.append(seconds)
            assert len(res.plan.poses) > 0
            time.sleep(0.3)  # a user's pace: the node's plan topics are done by then
        out[f'plan_service_{steps}_steps_p50_ms'] = float(np.percentile(times, 50) * 1e3)
        out[f'plan_service_{steps}_steps_p99_ms'] = float(np.percentile(times, 99) * 1e3)
    return out


def _timer_run(rate, load=False):
    with tempfile.TemporaryDirectory() as tmp:
        env = _env(tmp)
        from harness.reliability import Hog
        hog = Hog(WINDOW_S + 6, processes=2) if load else None
        try:
            res = subprocess.run([sys.executable, '-c', TIMER_SCRIPT, str(rate), str(WINDOW_S)],
                                 env=env, capture_output=True, text=True, timeout=60)
        finally:
            if hog is not None:
                hog.stop()
    data = json.loads(res.stdout.strip().splitlines()[-1])
    late = np.array(data['late_ns']) * 1e-6
    return {'achieved_ratio': (data['count'] - 1) / (data['span_s'] * rate) if data['span_s']
            else 0.0,
            'missed_ticks': data['missed'],
            'p50_late_ms': float(np.percentile(late, 50)),
            'p99_late_ms': float(np.percentile(late, 99)),
            'max_late_ms': float(late.max()),  # below one period: later is a missed tick
            'max_gap_ms': data['max_gap_ns'] * 1e-6}


def run() -> dict:
    """Run every measurement and return the flat results dict."""
    results = {}
    for rate in (100, 500, 1000):
        r = _node_run(rate)
        for key in ('achieved_ratio', 'skipped', 'duplicates', 'p50_late_ms', 'p99_late_ms',
                    'max_late_ms', 'received_ratio'):
            results[f'stream_{rate}hz_{key}'] = r[key]
        t = _timer_run(rate)
        for key, value in t.items():
            results[f'rclpy_timer_{rate}hz_{key}'] = value
    for rt, tag in ((0, 'loaded'), (50, 'loaded_rt')):
        r = _node_run(1000, load=True, rt=rt, window_s=LOADED_WINDOW_S)
        for key in ('achieved_ratio', 'skipped', 'p50_late_ms', 'p99_late_ms', 'max_late_ms',
                    'late_samples'):
            results[f'stream_1000hz_{tag}_{key}'] = r[key]
        if rt:
            results['stream_1000hz_loaded_rt_fifo_applied'] = r['rt_fifo']
    t = _timer_run(1000, load=True)
    for key, value in t.items():
        results[f'rclpy_timer_1000hz_loaded_{key}'] = value
    with _streaming_node(100) as (_, client, _, _, _):
        results.update(_plan_latency(client))
    results.update(_recording_cost())
    return results


def _recording_cost():
    """
    CPU of one node at 1 kHz in alternating windows without and with recording.

    ``record.enabled`` applies to the next plan: the bench sets it, plans (a takeover of the
    running walk), waits RECORD_SETTLE_S (the plan topics and the new bag are written) and
    measures the node process's CPU over RECORD_WINDOW_S. Windows: off, on, off, ... off
    (RECORD_PAIRS on-windows). Each on-window is compared with the mean of the off-windows
    around it (one process, neighbouring seconds: separate node processes differ by a few
    hundredths of a core on this shared VM, as much as recording costs); the figure is the
    median of those ratios, and every ratio is listed. Beside it, from the same windows: the
    bag writer threads' CPU (by their OS thread name) over the rest of the node's.
    """
    from nav_msgs.srv import GetPlan
    from harness.node import wait_for
    from harness.reliability import Services
    from biped_gait_planner.threadnames import BAG_WRITER
    cpu, writer, dropped, late, worst, counts = [], [], [], [], [], []
    with _streaming_node(RECORD_RATE_HZ) as (proc, client, cart, diags, tmp):
        services = Services(client)
        time.sleep(RECORD_SETTLE_S)
        for window in range(2 * RECORD_PAIRS + 1):
            record = window % 2 == 1
            if window:
                services.set_parameter('record.enabled', record)
                res, _ = services.call(GetPlan, 'plan', GetPlan.Request(), timeout=60.0)
                assert len(res.plan.poses) > 0
                time.sleep(RECORD_SETTLE_S)
            n0 = len(cart)
            w0 = _task_cpu_s(proc.pid, BAG_WRITER) if record else {}
            cpu0, t0 = _cpu_s(proc.pid), time.monotonic()
            time.sleep(RECORD_WINDOW_S)
            seconds = time.monotonic() - t0
            cpu.append((_cpu_s(proc.pid) - cpu0) / seconds)
            counts.append(len(cart) - n0)
            if record:
                w1 = _task_cpu_s(proc.pid, BAG_WRITER)
                writer.append(sum(w1[t] - w0[t] for t in w1 if t in w0) / seconds)
                diag = _diag_values(diags, wait_for)
                dropped.append(int(diag['recording_dropped']))
                late.append(float(diag['recent_p99_lateness_ms']))
                worst.append(float(diag['recent_max_lateness_ms']))
        bags = sorted(p for p in (Path(tmp) / 'bags').iterdir() if p.is_dir())
    off, on = cpu[0::2], cpu[1::2]
    ratios = [on[i] / (0.5 * (off[i] + off[i + 1])) - 1.0 for i in range(RECORD_PAIRS)]
    # The bag writer threads' own CPU over the rest of the node, in the same on-window: what
    # the host's drift between windows cannot blur (it leaves out the ~0.5 us per message the
    # stream thread spends queueing).
    writers = [w / (c - w) for w, c in zip(writer, on)]
    return {
        'record_1000hz_cpu_ratio_off': float(np.mean(off)),
        'record_1000hz_cpu_ratio_on': float(np.mean(on)),
        'record_1000hz_cpu_overhead_ratio': float(np.median(ratios)),
        'record_1000hz_cpu_overhead_ratio_runs': [round(r, 4) for r in ratios],
        'record_1000hz_writer_cpu_ratio': float(np.median(writers)),
        'record_1000hz_writer_cpu_ratio_runs': [round(r, 4) for r in writers],
        # Two setpoint topics at the stream rate.
        'record_1000hz_writer_us_per_msg': float(np.median(writer)
                                                 / (2 * RECORD_RATE_HZ) * 1e6),
        'record_1000hz_dropped': int(sum(dropped)),
        'record_1000hz_bags': len(bags),
        'record_1000hz_received_ratio': float(min(counts) / (RECORD_WINDOW_S * RECORD_RATE_HZ)),
        'record_1000hz_p99_late_ms': float(max(late)),
        'record_1000hz_max_late_ms': float(max(worst)),
    }


if __name__ == '__main__':
    t0 = time.monotonic()
    res = run()
    res['bench_node_wall_s'] = time.monotonic() - t0
    print(json.dumps(res, indent=1, sort_keys=True))
