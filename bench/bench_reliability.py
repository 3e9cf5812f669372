"""
Benchmark figures of issue 5 (reliability): service and parameter fuzzing against a live node.

``run()`` returns a flat dict (units in the key names), in about 40 s. One node process
(200 Hz, recording, isolated ROS domain, temporary folders):

- ``service_fuzz_*``: 8 clients send the hostile mix of ``harness/service_fuzz.py``
  at once; answer time p50/p99/max, busy refusals, node RSS growth, samples skipped;
- ``plan_service_10_steps_recording_200hz_*``: ``~/plan`` of 10-step walks one at a time from
  a persistent client after the fuzzing, with the node recording at 200 Hz (bench_node's
  ``plan_service_10_steps_*`` is the same call at 100 Hz without recording);
- ``param_fuzz_*``: the seeded update mix of ``harness/param_fuzz.py`` through
  SetParameters: updates per second, answer p50, and mismatches with the model (0 expected).

Run: ``.venv/bin/python bench/bench_reliability.py`` (prints JSON).
"""

import json
from pathlib import Path
import random
import sys
import tempfile
import threading
import time

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / 'bench'))
NODE = '/gait_planner'
CLIENTS = 8


def _env(tmp):
    from benchlib import isolated_env
    return isolated_env(tmp, domains=(231, 232))


def _service_fuzz(client, services, cart, proc, log, out):
    from harness.reliability import rss_mb, stamp_gaps
    from harness.service_fuzz import request_worker
    warm = []
    threads = [threading.Thread(target=request_worker,
                                args=(services[i], 900 + i, 20, warm,
                                      threading.Event(), cart))
               for i in range(CLIENTS)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    time.sleep(1.5)
    rss0 = rss_mb(proc.pid)
    busy0 = log.read_text().count(' rejected: busy')
    n0 = len(cart)
    results, stop = [], threading.Event()
    threads = [threading.Thread(target=request_worker,
                                args=(services[i], 100 + i, 80, results, stop,
                                      cart))
               for i in range(CLIENTS)]
    t0 = time.monotonic()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    wall = time.monotonic() - t0
    time.sleep(1.5)
    times = np.array([r[2] for r in results]) * 1e3
    skipped, dup = stamp_gaps(list(cart[n0:]), 5_000_000)
    out.update({
        'service_fuzz_requests': len(results),
        'service_fuzz_requests_per_s': len(results) / wall,
        'service_fuzz_answer_p50_ms': float(np.percentile(times, 50)),
        'service_fuzz_answer_p99_ms': float(np.percentile(times, 99)),
        'service_fuzz_answer_max_ms': float(times.max()),
        'service_fuzz_busy_refusals': log.read_text().count(' rejected: busy') - busy0,
        'service_fuzz_rss_growth_mb': rss_mb(proc.pid) - rss0,
        'service_fuzz_stream_skipped': skipped + dup,
        'service_fuzz_node_alive': proc.poll() is None,
    })


def _refusals_since(log, offset):
    """Return the ``~/plan ... rejected: reason`` lines of the node log after ``offset``."""
    text = log.read_text()[offset:]
    return [line.split(' rejected: ', 1)[1] for line in text.splitlines()
            if '~/plan (' in line and ' rejected: ' in line]


def _sequential_plans(services, log, out, calls=15):
    """
    ``~/plan`` of 10-step walks one at a time (each answered before the next is sent).

    A refusal does not stop the bench: it is counted with the node's reason (its log line),
    ``plan_service_10_steps_recording_200hz_refused`` (0 expected: a sequential client must
    never be refused).
    """
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.srv import GetPlan
    services.set_parameter('walk.num_steps', 10)
    times, reasons = [], []
    for _ in range(calls):
        offset = len(log.read_text())
        req = GetPlan.Request(start=PoseStamped(), goal=PoseStamped())  # num_steps steps
        res, seconds = services.call(GetPlan, 'plan', req)
        if res.plan.poses:
            times.append(seconds * 1e3)
        else:
            time.sleep(0.2)  # the node logs the refusal after answering
            reasons += _refusals_since(log, offset) or ['(no log line)']
        time.sleep(0.3)
    key = 'plan_service_10_steps_recording_200hz'
    out[f'{key}_n'] = len(times)
    out[f'{key}_p50_ms'] = float(np.percentile(times, 50)) if times else None
    out[f'{key}_p99_ms'] = float(np.percentile(times, 99)) if times else None
    out[f'{key}_refused'] = len(reasons)
    out[f'{key}_refusals'] = reasons


def _param_fuzz(services, out, updates=400):
    from biped_gait_planner.core.params import PARAMETER_SPECS
    from rcl_interfaces.srv import GetParameters, SetParameters
    from harness.reliability import param_msg, value_of
    from harness.param_fuzz import predict_update, random_update
    names = [s.name for s in PARAMETER_SPECS]
    res, _ = services.call(GetParameters, 'get_parameters', GetParameters.Request(names=names))
    current = {n: value_of(v) for n, v in zip(names, res.values)}
    rng = random.Random(77)
    times, mismatches, accepted = [], 0, 0
    t0 = time.monotonic()
    for _ in range(updates):
        name, value, kind = random_update(rng, current)
        res, seconds = services.call(SetParameters, 'set_parameters', SetParameters.Request(
            parameters=[param_msg(name, value, kind)]))
        times.append(seconds * 1e3)
        ok, reason, new, _ = predict_update(current, [(name, value, kind)])
        result = res.results[0]
        mismatches += (result.successful != ok) or (reason is not None
                                                    and result.reason != reason)
        accepted += ok
        current = new
    wall = time.monotonic() - t0
    out.update({'param_fuzz_updates': updates, 'param_fuzz_accepted': accepted,
                'param_fuzz_mismatches': mismatches,
                'param_fuzz_updates_per_s': updates / wall,
                'param_fuzz_answer_p50_ms': float(np.percentile(times, 50))})


def run() -> dict:
    """Run every measurement and return the flat results dict."""
    from sensor_msgs.msg import JointState
    from harness.reliability import Client, Services, start_node, wait_for
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        env = _env(tmp)
        log = Path(tmp) / 'node.log'
        proc = start_node(env, {'stream.rate_hz': 200.0, 'walk.num_steps': 2,
                                'record.directory': str(Path(tmp) / 'bags')}, log)
        client = Client(env, 'bench_reliability')
        try:
            cart = client.subscribe(JointState, f'{NODE}/setpoints', 5000)
            if not wait_for(lambda: len(cart) > 50, 30.0):
                raise RuntimeError('node did not stream: ' + log.read_text()[-2000:])
            services = [Services(client) for _ in range(CLIENTS)]
            _service_fuzz(client, services, cart, proc, log, out)
            _sequential_plans(services[0], log, out)
            _param_fuzz(services[0], out)
            out['goals'] = {'plan_service_10_steps_recording_200hz_refused': '== 0'}
        finally:
            client.close()
            proc.terminate()
            try:
                proc.wait(20)
            except Exception:  # noqa: B902
                proc.kill()
    return out


if __name__ == '__main__':
    t0 = time.monotonic()
    res = run()
    res['bench_reliability_wall_s'] = time.monotonic() - t0
    print(json.dumps(res, indent=1, sort_keys=True))
