"""
Soak run of the gait_planner node (issue 5): 1 kHz with recording for ``--minutes`` (10).

Starts the node (isolated ROS domain, LOCALHOST discovery, temporary log and bag folders), keeps
it walking (a new 30-step walk whenever the current one is about to end, so that takeovers and
new bags happen too), and every 10 s prints one JSON line: the node's RSS (VmRSS), the samples
received, skipped and duplicated, the drift between the newest stamp received and the clock,
and the node's lateness figures from /diagnostics. At the end it prints a JSON summary (memory
slope in MB per minute, drift range, totals) and exits 1 if a sample was skipped or repeated.

Run: ``make soak`` or ``.venv/bin/python bench/soak.py --minutes 3``.
"""

import argparse
import json
import os
from pathlib import Path
import signal
import sys
import tempfile
import time

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / 'bench'))
NODE = '/gait_planner'
RATE_HZ = 1000.0
PERIOD_NS = 1_000_000


def _env(tmp):
    from benchlib import isolated_env
    return isolated_env(tmp, domains=(201, 230))


class _Counter:
    """Checks the stamps as they arrive (memory stays flat in the test process too)."""

    def __init__(self):
        self.count = 0
        self.skipped = 0
        self.duplicates = 0
        self.last = None
        self.last_hip_x = 0.0
        self.drift_ns = []

    def __call__(self, msg):
        s = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if self.last is not None:
            d = s - self.last
            if d <= 0:
                self.duplicates += 1
            elif d > PERIOD_NS:
                self.skipped += int(round(d / PERIOD_NS)) - 1
        self.last = s
        self.count += 1
        self.last_hip_x = msg.position[6]
        if self.count % 100 == 0:
            self.drift_ns.append(time.time_ns() - s)


def soak(minutes, report_s=10.0, out=sys.stdout):
    """Run the soak; return the summary dict."""
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.srv import GetPlan
    from sensor_msgs.msg import JointState
    from harness.reliability import Client, rss_mb, Services, start_node, wait_for

    with tempfile.TemporaryDirectory() as tmp:
        env = _env(tmp)
        for key in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_LOG_DIR'):
            os.environ[key] = env[key]
        log = Path(tmp) / 'node.log'
        proc = start_node(env, {'stream.rate_hz': RATE_HZ, 'walk.num_steps': 30,
                                'record.directory': str(Path(tmp) / 'bags')}, log)
        client = Client(env, 'soak_client')
        counter = _Counter()
        client.node.create_subscription(JointState, f'{NODE}/setpoints', counter,
                                        _qos(5000))
        diag = {}

        def on_diag(msg):
            diag.clear()
            diag.update({kv.key: kv.value for kv in msg.status[0].values})
        client.node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, _qos(10))
        services = Services(client)
        rows = []
        try:
            if not wait_for(lambda: counter.count > 1000, 60.0):
                raise RuntimeError('node did not stream: ' + log.read_text()[-2000:])
            t0 = time.monotonic()
            end = t0 + minutes * 60.0
            next_report = t0
            next_plan = t0 + 20.0
            while time.monotonic() < end and proc.poll() is None:
                now = time.monotonic()
                if now >= next_plan:  # keep walking: a takeover and a new bag every 20 s
                    req = GetPlan.Request()
                    req.goal.pose.position.x = counter.last_hip_x + 7.5
                    req.start.pose.orientation.w = req.goal.pose.orientation.w = 1.0
                    services.call(GetPlan, 'plan', req, timeout=10.0)
                    next_plan += 20.0
                if now >= next_report:
                    drift = np.array(counter.drift_ns[-100:] or [0]) * 1e-6
                    row = {'t_s': round(now - t0, 1), 'rss_mb': round(rss_mb(proc.pid), 2),
                           'samples': counter.count, 'skipped': counter.skipped,
                           'duplicates': counter.duplicates,
                           'drift_ms_median': round(float(np.median(drift)), 3),
                           'drift_ms_max': round(float(drift.max()), 3),
                           'p99_late_ms': float(diag.get('p99_lateness_ms', 'nan')),
                           'recent_p99_late_ms': float(diag.get('recent_p99_lateness_ms',
                                                                'nan')),
                           'max_late_ms': float(diag.get('max_lateness_ms', 'nan')),
                           'recording_dropped': int(diag.get('recording_dropped', 0)),
                           'recording_errors': int(diag.get('recording_errors', 0))}
                    rows.append(row)
                    print(json.dumps(row), file=out, flush=True)
                    next_report += report_s
                time.sleep(0.2)
            alive = proc.poll() is None
        finally:
            client.close()
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
                try:
                    proc.wait(60)
                except Exception:  # noqa: B902
                    proc.kill()
        bags = sorted((Path(tmp) / 'bags').glob('walk_*'))
        closed = sum((b / 'metadata.yaml').exists() for b in bags)
    t = np.array([r['t_s'] for r in rows])
    rss = np.array([r['rss_mb'] for r in rows])
    # Memory slope after the first minute (caches warm).
    sel = t >= min(60.0, t[-1] / 2)
    slope = float(np.polyfit(t[sel] / 60.0, rss[sel], 1)[0]) if sel.sum() >= 3 else 0.0
    drift = np.array([r['drift_ms_median'] for r in rows[1:]] or [0.0])
    summary = {
        'soak_minutes': minutes, 'soak_alive': alive, 'soak_samples': counter.count,
        'soak_skipped': counter.skipped, 'soak_duplicates': counter.duplicates,
        'soak_rss_start_mb': float(rss[0]), 'soak_rss_end_mb': float(rss[-1]),
        'soak_rss_max_mb': float(rss.max()), 'soak_rss_slope_mb_per_min': slope,
        'soak_drift_median_ms_min': float(drift.min()),
        'soak_drift_median_ms_max': float(drift.max()),
        'soak_p99_late_ms': rows[-1]['p99_late_ms'], 'soak_max_late_ms': rows[-1]['max_late_ms'],
        'soak_recording_dropped': rows[-1]['recording_dropped'],
        'soak_recording_errors': rows[-1]['recording_errors'],
        'soak_bags': len(bags), 'soak_bags_closed': closed,
    }
    return summary


def _qos(depth):
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE)


def main(argv=None):
    """Parse the options, run the soak, print the summary; exit 1 on a lost sample."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--minutes', type=float, default=10.0, help='length (default 10)')
    args = parser.parse_args(argv)
    summary = soak(args.minutes)
    print(json.dumps(summary, indent=1, sort_keys=True))
    ok = (summary['soak_alive'] and summary['soak_skipped'] == 0
          and summary['soak_duplicates'] == 0
          and summary['soak_bags'] == summary['soak_bags_closed'])
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
