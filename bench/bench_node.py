"""
Benchmark of the gait_planner node's stream and recording, measured where users are (issue 14).

``run()`` returns a flat dict (units in the key names). Each measurement starts its own node
process (isolated ROS domain, LOCALHOST discovery, temporary log and bag folders) and measures
it from another process, ``bench/probe.py`` (the venv's python, one persistent
``SingleThreadedExecutor``):

- ``stream_<rate>hz_*`` at 100, 500, 1000 Hz: a raw subscriber records each sample's receive
  time (system clock, the clock of the stamps) and reads only its header stamp:
  ``lag = receive time - stamp``; ``on_time_ratio`` = samples received within 1 ms of their
  stamp / samples due in the window (the stamps of the walk's grid in it, so a lost sample
  counts against it); ``never_received``; ``p50/p99/max_lag_ms``; ``due`` (the n);
- ``stream_1000hz_sagittal_*``: the same at 1 kHz of the sagittal walk (``walk.lateral:
  false``, 9 channels and 6 joints against the default 3D walk's 12 and 10);
- ``stream_1000hz_loaded_*``: the same with both cores busy (a CPU hog per core, started and
  stopped here), ``stream_1000hz_loaded_rt_*`` with ``stream.realtime_priority`` 50 and the
  subscriber SCHED_FIFO 49 (a user's controller under load would be real-time as well);
- ``node_stream_*``: the node's own view, from /diagnostics (lateness of its publish calls
  against their deadlines, before the middleware: not what a subscriber sees);
- ``rclpy_publisher_<rate>hz_*`` (idle at each rate, loaded, loaded with SCHED_FIFO): the
  baseline of the stream, a plain rclpy timer publishing a 12-joint ``JointState`` stamped
  with its slot, in a process of its own, measured by the same subscriber the same way: what
  any rclpy publisher gets through DDS on this machine;
- ``rclpy_timer_<rate>hz_*`` (idle, loaded, loaded with SCHED_FIFO): the timer alone, its
  callbacks against the slots of its own grid in its own process (no DDS: the floor of the
  executor's wake-ups; the slots rcl skipped are never received);
- recording at 1 kHz: CPU of one node process in alternating 7.5 s windows without and with
  recording (``record.enabled`` applies to the next plan), each once the new walk's plan
  topics and bag are written (steady state); the median of the on/off ratios, and drops.

The ``~/plan`` latency is ``bench_plan.py``'s. Run: ``.venv/bin/python bench/bench_node.py``
(prints JSON).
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

PROBE = ROOT / 'bench' / 'probe.py'
RATES_HZ = (100, 500, 1000)
WINDOW_S = 5.0
# Loaded runs: long enough for the node's last-10-s lateness figures to cover the load only.
LOADED_WINDOW_S = 10.5
RT_PRIORITY = 50
#: The subscriber's (and the timer's) SCHED_FIFO priority in the real-time runs.
PROBE_RT_PRIORITY = 49
#: Recording cost: on-windows (between off-windows), their length and the wait before each.
RECORD_PAIRS = 5
RECORD_RATE_HZ = 1000.0
#: Settle + window > the node's 10 s lateness window: the p99 excludes the plan itself.
RECORD_WINDOW_S = 7.5
RECORD_SETTLE_S = 3.0
NODE = '/gait_planner'
#: Figures of the subscriber and of the timer, and those of the node's own view.
PROBE_KEYS = ('on_time_ratio', 'never_received', 'p50_lag_ms', 'p99_lag_ms', 'max_lag_ms',
              'due', 'duplicates', 'off_grid')
NODE_KEYS = ('p50_late_ms', 'p99_late_ms', 'max_late_ms', 'late_samples')
GOALS = {
    'stream_1000hz_on_time_ratio': '>= 0.999',
    'stream_1000hz_loaded_rt_on_time_ratio': '>= 0.999',
    'stream_1000hz_loaded_rt_p99_lag_ms': '<= 0.5',
    'record_1000hz_cpu_overhead_ratio': '<= 0.20',
}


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
def _streaming_node(rate, rt=0, subscribe=False, extra=None):
    """
    Start a node streaming at ``rate`` (40-step walks, not recording) and a client of it.

    ``extra``: more parameters of the node (e.g. ``walk.lateral: false``).

    Yields ``(proc, client, cart, diags, env, tmp)``: the process, the client node, the
    setpoints received in this process (only with ``subscribe``: a 1 kHz subscriber here costs
    a core's share that the probe runs would miss), /diagnostics (lists that grow), the
    environment of the run's processes and its temporary folder.
    """
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState
    from harness.node import Client, start_node, wait_for
    with tempfile.TemporaryDirectory() as tmp:
        env = _env(tmp)
        settings = {'stream.rate_hz': float(rate), 'walk.num_steps': 40,
                    'record.enabled': 'false', 'record.directory': str(Path(tmp) / 'bags'),
                    'stream.realtime_priority': rt, **(extra or {})}
        proc = start_node(env, settings, Path(tmp) / 'node.log')
        client = Client(env, 'bench_client')
        try:
            cart = client.subscribe(JointState, f'{NODE}/setpoints', 2000) if subscribe else []
            diags = client.subscribe(DiagnosticArray, '/diagnostics', 100)
            streaming = (lambda: len(cart) > rate) if subscribe else (
                lambda: diags and int(_values(diags[-1]).get('samples_published', 0)) > 0)
            if not wait_for(streaming, 30.0):
                raise RuntimeError('node did not stream: '
                                   + (Path(tmp) / 'node.log').read_text()[-2000:])
            yield proc, client, cart, diags, env, tmp
        finally:
            client.close()
            proc.terminate()
            proc.wait(20)


def _values(msg):
    return {kv.key: kv.value for kv in msg.status[0].values}


def _diag_values(box, wait_for):
    n = len(box)
    wait_for(lambda: len(box) > n, 3.0)
    return _values(box[-1])


def _probe(env, args, fifo=0, timeout=90.0):
    """Run ``bench/probe.py`` (another process) and return its JSON."""
    cmd = [sys.executable, str(PROBE)] + (['--fifo', str(fifo)] if fifo else []) + list(args)
    res = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)
    if res.returncode != 0:
        raise RuntimeError(f'{" ".join(cmd)} failed ({res.returncode}): {res.stderr[-2000:]}')
    return json.loads(res.stdout.strip().splitlines()[-1])


def _figures(data, rate):
    from benchlib import grid_figures
    out = grid_figures(data['planned_ns'], data['at_ns'], int(round(1e9 / rate)),
                       data['t0_ns'], data['t1_ns'])
    out['fifo'] = data['fifo']
    return out


@contextlib.contextmanager
def _hogged(load):
    """Keep every core busy (one CPU hog per core) while the block runs, when ``load``."""
    from harness.reliability import Hog
    hog = Hog(120.0, processes=os.cpu_count() or 2) if load else None
    try:
        if hog is not None:
            time.sleep(0.5)
        yield
    finally:
        if hog is not None:
            hog.stop()


def _node_run(rate, rt=0, load=False, window_s=WINDOW_S, extra=None):
    """Stream at ``rate``; return the subscriber's figures and the node's own (``node_``)."""
    from harness.node import wait_for
    with _streaming_node(rate, rt=rt, extra=extra) as (_, _, _, diags, env, _):
        with _hogged(load):
            data = _probe(env, ['stream', f'{NODE}/setpoints', str(rate), str(window_s)],
                          fifo=PROBE_RT_PRIORITY if rt else 0)
            diag = _diag_values(diags, wait_for)
    out = _figures(data, rate)
    # The node's own lateness figures, over its last 10 s (/diagnostics' recent window): the
    # loaded runs' window is that long (load only); the idle runs' 10 s are mostly the probe's
    # run (its start-up, 2 s warm-up, window and grace).
    out['node_p50_late_ms'] = float(diag['recent_p50_lateness_ms'])
    out['node_p99_late_ms'] = float(diag['recent_p99_lateness_ms'])
    out['node_max_late_ms'] = float(diag['recent_max_lateness_ms'])
    # Samples the node published more than a period late, over the same 10 s.
    out['node_late_samples'] = int(diag['recent_late_samples'])
    out['node_rt_fifo'] = diag['realtime_policy_fifo'] == 'True'
    return out


def _timer_run(rate, load=False, fifo=0, window_s=WINDOW_S):
    """Run the rclpy timer baseline at ``rate`` in its own process; return its figures."""
    with tempfile.TemporaryDirectory() as tmp:
        env = _env(tmp)
        with _hogged(load):
            data = _probe(env, ['timer', str(rate), str(window_s)], fifo=fifo)
    return _figures(data, rate)


def _publisher_run(rate, load=False, fifo=0, window_s=WINDOW_S):
    """Run the rclpy publisher baseline at ``rate`` and the subscriber; return the figures."""
    with tempfile.TemporaryDirectory() as tmp:
        env = _env(tmp)
        cmd = [sys.executable, str(PROBE)] + (['--fifo', str(fifo)] if fifo else []) + [
            'publisher', str(rate), str(window_s + 60.0)]
        pub = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE, text=True)
        try:
            with _hogged(load):
                data = _probe(env, ['stream', '/bench_publisher/setpoints', str(rate),
                                    str(window_s)], fifo=fifo)
        finally:
            pub.terminate()
            pub.communicate(timeout=20)
    return _figures(data, rate)


def _put(results, prefix, figures):
    for key in PROBE_KEYS:
        results[f'{prefix}_{key}'] = figures[key]
    for key in NODE_KEYS:
        if f'node_{key}' in figures:
            results[f'node_{prefix}_{key}'] = figures[f'node_{key}']


def run() -> dict:
    """Run every measurement and return the flat results dict."""
    results = {}
    for rate in RATES_HZ:
        _put(results, f'stream_{rate}hz', _node_run(rate))
        _put(results, f'rclpy_publisher_{rate}hz', _publisher_run(rate))
        _put(results, f'rclpy_timer_{rate}hz', _timer_run(rate))
    # The default walk is the 3D one (12 channels); the sagittal walk's 9, for comparison.
    _put(results, 'stream_1000hz_sagittal', _node_run(1000, extra={'walk.lateral': 'false'}))
    for rt, tag in ((0, 'loaded'), (RT_PRIORITY, 'loaded_rt')):
        r = _node_run(1000, load=True, rt=rt, window_s=LOADED_WINDOW_S)
        _put(results, f'stream_1000hz_{tag}', r)
        if rt:
            results['stream_1000hz_loaded_rt_fifo_applied'] = r['node_rt_fifo']
            results['stream_1000hz_loaded_rt_subscriber_fifo'] = r['fifo']
    _put(results, 'rclpy_publisher_1000hz_loaded',
         _publisher_run(1000, load=True, window_s=LOADED_WINDOW_S))
    _put(results, 'rclpy_publisher_1000hz_loaded_rt',
         _publisher_run(1000, load=True, fifo=PROBE_RT_PRIORITY, window_s=LOADED_WINDOW_S))
    _put(results, 'rclpy_timer_1000hz_loaded', _timer_run(1000, load=True,
                                                          window_s=LOADED_WINDOW_S))
    t = _timer_run(1000, load=True, fifo=PROBE_RT_PRIORITY, window_s=LOADED_WINDOW_S)
    _put(results, 'rclpy_timer_1000hz_loaded_rt', t)
    results['rclpy_timer_1000hz_loaded_rt_fifo_applied'] = t['fifo']
    results.update(_recording_cost())
    results['goals'] = dict(GOALS)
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
    node = _streaming_node(RECORD_RATE_HZ, subscribe=True)
    with node as (proc, client, cart, diags, _, tmp):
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
        'record_1000hz_cpu_overhead_ratio_n': len(ratios),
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
