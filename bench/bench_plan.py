"""
The headline benchmark: ``~/plan`` latency as a user's node sees it (issue 14).

One persistent client in this process (another process than the node) sends varied requests
one at a time, each answered before the next is sent, to a node that streams and records at
1 kHz (``stream.rate_hz: 1000``, ``record.enabled: true``):

- goals 0.5 .. 3 m ahead of the hip (estimated from the previous answer: its hip path and
  stamp), most as takeovers of the walk streamed (sent 0.2 .. 0.6 s after the previous
  answer), every :data:`REST_EVERY` th once the previous walk has ended (the robot stands);
- before every :data:`PARAM_EVERY` th request one parameter changes through the parameter
  service (timing, step and hip values of :data:`PARAM_CHANGES`, in turn), so the next plan
  finds cold caches.

``plan_service_1khz_recording_*``: ``p50_ms``, ``p99_ms``, ``max_ms`` and ``n`` of the answered
requests, the same by kind (``takeover_``, ``rest_``, ``after_param_``), ``refused`` (answers
without a plan, and requests not answered within 60 s) and ``refusals`` (the node's reasons,
from its log, with their counts), ``refused_busy`` (a sequential client must never be refused
as busy) and ``slowest`` (the five slowest answers: kind, distance, after a parameter change).
``plan_service_idle_*`` is the same mix, shorter, against a node streaming at 100 Hz
without recording, for comparison. The node plans its default walk, the 3D one;
``plan_service_sagittal_1khz_recording_*`` is the headline's setting with
``walk.lateral: false`` (the sagittal walk, a third of the planning work). The headline
keys lead ``bench/run.py``'s results.

Run: ``.venv/bin/python bench/bench_plan.py`` (prints JSON).
"""

import collections
import json
from pathlib import Path
import random
import sys
import tempfile
import time

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / 'bench'))

NODE = '/gait_planner'
REQUESTS = 110
IDLE_REQUESTS = 30
SAGITTAL_REQUESTS = 60
REST_EVERY = 6
PARAM_EVERY = 3
DISTANCES_M = (0.5, 3.0)
GAP_S = (0.2, 0.6)
#: The answer's hip path has one pose per this much walk time (the node's RESPONSE_INTERVAL_S).
PATH_INTERVAL_S = 0.1
CALL_TIMEOUT_S = 60.0
#: Parameter updates, applied in turn (each valid with the others' values).
PARAM_CHANGES = (
    ('timing.step_period_s', 0.85), ('step.length_m', 0.22), ('hip.max_height_m', 0.64),
    ('timing.step_period_s', 0.95), ('step.length_m', 0.27), ('hip.min_height_m', 0.61),
    ('timing.step_period_s', 0.9), ('step.length_m', 0.25), ('hip.max_height_m', 0.63),
    ('hip.min_height_m', 0.62),
)
HEADLINE = ('plan_service_1khz_recording_p50_ms', 'plan_service_1khz_recording_p99_ms',
            'plan_service_1khz_recording_n', 'plan_service_1khz_recording_refused',
            'plan_service_1khz_recording_refused_busy')
GOALS = {'plan_service_1khz_recording_p50_ms': '<= 20',
         'plan_service_1khz_recording_p99_ms': '<= 50',
         'plan_service_1khz_recording_refused_busy': '== 0'}


class Walk:
    """Where the last planned walk is: its hip path and first stamp (from the answer)."""

    def __init__(self, response):
        """Read the walk of a ``~/plan`` answer (a nav_msgs/GetPlan response)."""
        poses = response.plan.poses
        self.x = np.array([p.pose.position.x for p in poses])
        self.t = np.arange(len(self.x)) * PATH_INTERVAL_S
        stamp = response.plan.header.stamp
        self.start_ns = stamp.sec * 1_000_000_000 + stamp.nanosec

    def hip_x_now(self):
        """Return the hip x streamed now (the walk's start before it starts, its end after)."""
        return float(np.interp((time.time_ns() - self.start_ns) * 1e-9, self.t, self.x))

    def end_ns(self):
        """Return the stamp at which the walk stands."""
        return self.start_ns + int(self.t[-1] * 1e9)


def _refusals_since(log, offset):
    """Return the reasons of the ``~/plan ... rejected: reason`` log lines after ``offset``."""
    text = log.read_text()[offset:]
    return [line.split(' rejected: ', 1)[1].strip() for line in text.splitlines()
            if '~/plan (' in line and ' rejected: ' in line]


def _request(x):
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.srv import GetPlan
    # The start left empty: from where the robot is (streamed, or standing).
    req = GetPlan.Request(start=PoseStamped(), goal=PoseStamped())
    req.goal.header.frame_id = 'odom'
    req.goal.pose.position.x = float(x)
    req.goal.pose.orientation.w = 1.0
    return req


def request_mix(services, log, count, seed):
    """
    Send ``count`` sequential ``~/plan`` requests of the mix; return one dict per request.

    Each dict has ``i`` (its index), ``kind`` (rest or takeover), ``distance_m``,
    ``after_param``, ``ms`` (None when refused or not answered) and ``reason`` (the node's,
    when refused).
    """
    from nav_msgs.srv import GetPlan
    rng = random.Random(seed)
    walk, rows, change = None, [], 0
    for i in range(count):
        rest = walk is None or i % REST_EVERY == 0
        after_param = i > 0 and i % PARAM_EVERY == 0
        if after_param:
            name, value = PARAM_CHANGES[change % len(PARAM_CHANGES)]
            change += 1
            services.set_parameter(name, value)
        if rest and walk is not None:
            # The robot stands: the previous walk (short, see below) has ended.
            while time.time_ns() < walk.end_ns() + 300_000_000:
                time.sleep(0.05)
        # The request before a rest one is short, so that waiting for its end is too.
        distance = (DISTANCES_M[0] if (i + 1) % REST_EVERY == 0
                    else rng.uniform(*DISTANCES_M))
        x = 0.0 if walk is None else walk.hip_x_now()
        offset = len(log.read_text())
        row = {'i': i, 'kind': 'rest' if rest else 'takeover', 'distance_m': distance,
               'after_param': after_param, 'ms': None, 'reason': None}
        try:
            res, seconds = services.call(GetPlan, 'plan', _request(x + distance),
                                         timeout=CALL_TIMEOUT_S)
        except TimeoutError:
            row['reason'] = f'no answer within {CALL_TIMEOUT_S:g} s'
            rows.append(row)
            continue
        if res.plan.poses:
            row['ms'] = seconds * 1e3
            walk = Walk(res)
        else:
            time.sleep(0.2)  # the node logs the refusal after answering
            reasons = _refusals_since(log, offset)
            row['reason'] = reasons[-1] if reasons else '(no log line)'
        rows.append(row)
        time.sleep(rng.uniform(*GAP_S))
    return rows


def figures(rows, prefix):
    """Return the latency figures of ``rows`` (of :func:`request_mix`) under ``prefix``."""
    out = {}

    def put(tag, values):
        values = [v for v in values if v is not None]
        out[f'{prefix}{tag}n'] = len(values)
        for name, q in (('p50', 50), ('p99', 99), ('max', 100)):
            out[f'{prefix}{tag}{name}_ms'] = (float(np.percentile(values, q)) if values
                                              else None)
    put('_', [r['ms'] for r in rows])
    put('_takeover_', [r['ms'] for r in rows if r['kind'] == 'takeover'])
    put('_rest_', [r['ms'] for r in rows if r['kind'] == 'rest'])
    put('_after_param_', [r['ms'] for r in rows if r['after_param']])
    # The tail, to read where it comes from: the five slowest answers and what they were.
    slowest = sorted((r for r in rows if r['ms'] is not None), key=lambda r: -r['ms'])[:5]
    out[f'{prefix}_slowest'] = [
        f"{r['ms']:.1f} ms: request {r['i']}, {r['kind']}, {r['distance_m']:.2f} m"
        + (', after a parameter change' if r['after_param'] else '') for r in slowest]
    refused = [r['reason'] for r in rows if r['ms'] is None]
    out[f'{prefix}_requests'] = len(rows)
    out[f'{prefix}_refused'] = len(refused)
    out[f'{prefix}_refused_busy'] = sum(1 for r in refused if r.startswith('busy'))
    out[f'{prefix}_refusals'] = [f'{n} x {reason}' for reason, n in
                                 collections.Counter(refused).most_common()]
    return out


def measure(settings, count, prefix, seed):
    """Start a node with ``settings``, send the mix and return its figures."""
    from diagnostic_msgs.msg import DiagnosticArray
    from benchlib import isolated_env
    from harness.reliability import Client, Services, start_node, stop_node, wait_for
    with tempfile.TemporaryDirectory() as tmp:
        env = isolated_env(tmp, domains=(201, 230))
        log = Path(tmp) / 'node.log'
        settings = dict(settings, **{'record.directory': str(Path(tmp) / 'bags'),
                                     'walk.plan_on_startup': 'false'})
        proc = start_node(env, settings, log)
        client = Client(env, 'bench_plan')
        try:
            diags = client.subscribe(DiagnosticArray, '/diagnostics', 10)
            if not wait_for(lambda: diags, 30.0):
                raise RuntimeError('node did not start: ' + log.read_text()[-2000:])
            rows = request_mix(Services(client), log, count, seed)
            n = len(diags)
            wait_for(lambda: len(diags) > n, 3.0)
            values = {kv.key: kv.value for kv in diags[-1].status[0].values}
        finally:
            stop_node(proc, client)
    out = figures(rows, prefix)
    out[f'{prefix}_node_busy_refusals'] = int(values['plan_busy_refusals'])
    return out


def run() -> dict:
    """Run the headline and the idle comparison; return the flat figures."""
    out = measure({'stream.rate_hz': 1000.0, 'record.enabled': 'true'}, REQUESTS,
                  'plan_service_1khz_recording', seed=14)
    out.update(measure({'stream.rate_hz': 100.0, 'record.enabled': 'false'}, IDLE_REQUESTS,
                       'plan_service_idle', seed=15))
    out.update(measure({'stream.rate_hz': 1000.0, 'record.enabled': 'true',
                        'walk.lateral': 'false'}, SAGITTAL_REQUESTS,
                       'plan_service_sagittal_1khz_recording', seed=16))
    out['goals'] = dict(GOALS)
    out['headline'] = list(HEADLINE)
    return out


if __name__ == '__main__':
    t0 = time.monotonic()
    res = run()
    res['bench_plan_wall_s'] = time.monotonic() - t0
    print(json.dumps(res, indent=1))
