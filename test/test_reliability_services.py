"""
Service fuzzing of a running, recording node (issue 5).

Over 1000 ``~/plan`` (nav_msgs/GetPlan) and ``~/start`` (std_srvs/Trigger) requests with hostile
content (NaN, inf, huge, negative, goals behind, empty and unknown frames, start == goal, goals
just within and just beyond the step limits) come from 8 service clients at once. Every request
is answered within MAX_ANSWER_S, the stream never misses a sample, and a refused request never
changes the walk. Each refused valid request is attributed to the reason the node logged for it,
which must be legitimate for that request (``harness/service_fuzz.py``: busy only while another
plan was in flight, ...), and at least 80 % of the valid requests are planned. The requests come
in two floods; the resident size of the idle node after the second may grow by a few kB per
request at most (no leak per request). ``~/stop`` and ``~/start``
at random moments then stop and resume the stream cleanly.

The node plans the sagittal walk (``walk.lateral: false``): what is tested is how it admits,
answers and forgets requests, which the kind of walk does not change, and a 3D plan costs
2-3 times as much (the floods would take 5 minutes). The 3D walk's requests are tested in
``test_node_ros_3d.py``.
"""

import os
import random
import threading
import time

from harness.reliability import (Client, NODE, rss_mb, Services, stamp_gaps, stamp_ns,
                                 start_node, stop_node, wait_for)
from harness.service_fuzz import (attribute, HIP_X, pose as _pose, refusals_in,
                                  request_worker)
from nav_msgs.srv import GetPlan
import numpy as np
import pytest
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

#: Fixed in CI (reproducible); ``BIPED_FUZZ_SEED=N`` explores other sequences.
SEED = int(os.environ.get('BIPED_FUZZ_SEED', '5'))
RATE_HZ = 200.0
PERIOD_NS = 5_000_000
CLIENTS = 8
REQUESTS = 1008  # two floods of 504 (the issue asked for 1000 or more)
# A liveness bound, not a speed goal (tests never assert on time; bench/ measures the answer
# times): no request may stall the node. A 460-step ZMP-hip plan takes ~0.4 s idle and up to
# ~2 s with 8 clients on a loaded 2-core machine, and a request may wait up to 2 s for the
# backlog and 3 s for the plans in progress before it is refused busy.
MAX_ANSWER_S = 15.0
# Resident growth per request over the second of two floods of 504 requests, each measured
# after the same ordinary walk and an idle heap trim (the first flood grows the heap to its
# working size; a leak of the answers, plans or bags, tens of kB each, grows with every one).
# Measured (issue 14): -8.6 to +11 kB per request (the idle resident size moves by a few MB
# between measurements). Now that about 95 % of the valid requests are planned (~400 a
# flood), a node keeping each planned walk's plan and answer (~1 MB) would grow by ~380 kB per
# request, one keeping only the answered path (~150 kB) by ~55 kB: both caught. With floods of
# 504 (a third of the suite's time was two floods of 1040) the same few MB of noise make up to
# ~23 kB per request.
MAX_SLOPE_KB_PER_REQUEST = 40.0
#: Of the valid requests under the flood, at least this share is planned.
MIN_PLANNED_SHARE = 0.8
FLOOD_TIMEOUT_S = 900


@pytest.fixture(scope='module')
def node(ros_env_module, tmp_path_factory):
    bags = tmp_path_factory.mktemp('bags')
    log = tmp_path_factory.mktemp('node_log') / 'node.log'
    proc = start_node(ros_env_module, {'stream.rate_hz': RATE_HZ, 'walk.num_steps': 2,
                                       'walk.lateral': 'false', 'record.directory': str(bags)},
                      log)
    client = Client(ros_env_module, 'service_fuzz_client')
    cart = client.subscribe(JointState, f'{NODE}/setpoints', 5000)
    if not wait_for(lambda: len(cart) > 20, 30.0):
        proc.kill()
        pytest.fail('node did not stream: ' + log.read_text()[-3000:])
    yield {'proc': proc, 'client': client, 'cart': cart, 'log': log, 'bags': bags}
    stop_node(proc, client)


def _settle(services):
    """Plan one 10-step walk from the streamed state (retrying busy refusals), then wait."""
    deadline = time.monotonic() + 15.0
    while not services.call(GetPlan, 'plan', GetPlan.Request())[0].plan.poses:
        assert time.monotonic() < deadline, 'the node refused a plain walk for 15 s'
        time.sleep(0.5)
    time.sleep(2.5)  # its plan topics and bag are written; the heap is trimmed when idle


def _flood(services, seed, per_client, cart):
    """Send ``per_client`` hostile requests from each client at once; return (results, wall)."""
    results, stop = [], threading.Event()
    threads = [threading.Thread(target=request_worker,
                                args=(services[i], seed + i, per_client, results, stop, cart))
               for i in range(len(services))]
    t0 = time.monotonic()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not stop.is_set(), [r for r in results if r[1] is None]
    return results, time.monotonic() - t0


def _idle_rss_mb(node, services):
    """Plan the same ordinary walk, wait until every bag is closed; return the idle RSS (MB)."""
    _settle(services)

    def all_closed():
        return all((p / 'metadata.yaml').exists() for p in node['bags'].iterdir())
    assert wait_for(all_closed, 60.0, 0.2), 'a bag stayed open 60 s after the walk'
    samples = []
    for _ in range(12):
        samples.append(rss_mb(node['proc'].pid))
        time.sleep(0.25)
    return min(samples)  # after the idle trim (malloc_trim), not a passing allocation


# A liveness guard, not a speed goal: the two floods take 1.5-3 minutes idle (this 2-core
# machine's speed varies from day to day by 2x) and up to twice that under make test-loaded.
@pytest.mark.timeout(FLOOD_TIMEOUT_S)
def test_hostile_requests_from_8_clients(node):
    proc, client, cart = node['proc'], node['client'], node['cart']
    services = [Services(client) for _ in range(CLIENTS)]
    per_client = REQUESTS // CLIENTS // 2
    n0 = len(cart)
    sent, floods, rss, tally, unexplained, wall = [], [], [], {}, [], 0.0
    for f in range(2):
        # Two floods of the same size: the first grows the heap to its working size (caches,
        # thread stacks, first bags); the growth over the second, per request, is the leak.
        offset = len(node['log'].read_text())
        results, seconds = _flood(services, SEED + 1 + 100 * f, per_client, cart)
        wall += seconds
        sent += results
        t, u = attribute(results, node['log'].read_text()[offset:], sent)
        for key, n in t.items():
            tally[key] = tally.get(key, 0) + n
        unexplained += u
        floods.append(results)
        rss.append(_idle_rss_mb(node, services[0]))
    results = floods[0] + floods[1]
    slope_kb = (rss[1] - rss[0]) * 1024.0 / len(floods[1])
    assert proc.poll() is None, 'the node died: ' + node['log'].read_text()[-3000:]
    assert len(results) == 2 * per_client * CLIENTS >= 1000
    times = np.array([r[2] for r in results])
    by_kind = {}
    for r in results:
        by_kind.setdefault(r[0], []).append(r)
    summary = {k: (len(v), round(max(r[2] for r in v) * 1e3, 1)) for k, v in by_kind.items()}
    valid = sum(1 for r in results if r[3] is True)
    planned = tally.get('planned', 0)
    report = (f'service fuzz: {len(results)} requests in {wall:.1f} s, max answer '
              f'{times.max() * 1e3:.1f} ms, p99 {np.percentile(times, 99) * 1e3:.1f} ms, p50 '
              f'{np.percentile(times, 50) * 1e3:.1f} ms; RSS {rss[0]:.1f} -> {rss[1]:.1f} MB '
              f'(second flood {slope_kb:.2f} kB per request); by kind (count, '
              f'max ms): {summary}; valid requests {valid}: {tally}; unexplained refusals '
              f'{len(unexplained)}: {unexplained[:10]}')
    print('\n' + report)
    assert times.max() < MAX_ANSWER_S, report
    # No leak per request: the second flood, after the first grew the heap to its working
    # size, leaves the idle node's resident size where the first left it.
    assert slope_kb < MAX_SLOPE_KB_PER_REQUEST, report
    log = node['log'].read_text()
    for r in results:
        if r[3] is False:
            assert not r[1], (r[0], r[6])  # refused: an empty path
    # Each refused valid request has a reason the node logged, legitimate for it; and most
    # valid requests are planned under the flood.
    assert not unexplained, report
    assert planned + sum(n for k, n in tally.items() if k != 'planned') == valid, report
    assert len(by_kind) >= 10
    # The stream went on: every sample on the 200 Hz grid, none twice.
    window = list(cart[n0:])
    assert len(window) >= 0.9 * RATE_HZ * wall
    skipped, duplicates = stamp_gaps(window, PERIOD_NS)
    assert skipped == 0 and duplicates == 0
    assert set(np.diff([stamp_ns(m) for m in window]).tolist()) == {PERIOD_NS}
    assert 'must be finite' in log and 'behind' in log and 'walk.max_request_steps' in log
    assert 'Traceback' not in log
    assert planned >= MIN_PLANNED_SHARE * valid, report


def test_stop_and_start_at_random_moments(node):
    proc, client, cart = node['proc'], node['client'], node['cart']
    services = Services(client)
    rng = random.Random(SEED + 100)
    answers = []
    for _ in range(12):
        time.sleep(rng.uniform(0.0, 0.3))
        res, s1 = services.call(Trigger, 'stop', Trigger.Request())
        assert res.success
        n = len(cart)
        time.sleep(rng.uniform(0.05, 0.2))
        res, s2 = services.call(Trigger, 'start', Trigger.Request())
        assert res.success, res.message
        answers += [s1, s2]
        assert wait_for(lambda: len(cart) > n + 5, 5.0)
    time.sleep(0.3)
    stamps = np.array([stamp_ns(m) for m in cart], dtype=np.int64)
    assert np.all(np.diff(stamps) > 0)  # a resumed walk never repeats a sample
    assert max(answers) < MAX_ANSWER_S
    assert proc.poll() is None


def test_valid_requests_one_at_a_time_are_all_planned(node):
    proc, client, cart = node['proc'], node['client'], node['cart']
    services = Services(client)
    rng = random.Random(SEED + 200)
    # Let the node finish the bags and plan topics the floods of the other tests left queued.

    def accepted():
        hip_x = cart[-1].position[HIP_X]
        req = GetPlan.Request(start=_pose(hip_x, ''), goal=_pose(hip_x + 1.0, ''))
        return len(services.call(GetPlan, 'plan', req)[0].plan.poses) > 0

    assert wait_for(accepted, 30.0, 0.5)
    times = []
    for i in range(20):
        # One client, one request at a time at a user's pace: each is planned at the first
        # ask (never `busy`: nothing else is in flight).
        hip_x = cart[-1].position[HIP_X]
        goal = hip_x + rng.uniform(2.0, 6.0) if i % 4 else hip_x
        req = GetPlan.Request(start=_pose(hip_x, ''), goal=_pose(goal, ''))
        offset = len(node['log'].read_text())
        res, seconds = services.call(GetPlan, 'plan', req)
        times.append(seconds)
        assert len(res.plan.poses) > 0, (f'request {i + 1} of 20 refused: ', [
            why for _, why in refusals_in(node['log'].read_text()[offset:])])
        time.sleep(0.6)  # a user's pace
    print(f'\nsequential plans: p50 {np.percentile(times, 50) * 1e3:.1f} ms, max '
          f'{max(times) * 1e3:.1f} ms')
    assert max(times) < MAX_ANSWER_S
    assert proc.poll() is None
