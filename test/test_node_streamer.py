"""Unit tests of the streaming thread (no ROS): grid, deadlines, takeover, real-time option."""

import contextlib
from fractions import Fraction
import json
import os
from pathlib import Path
import subprocess
import sys
import threading
import time

from biped_gait_planner.core.params import load_params
from biped_gait_planner.core.planner import plan_walk
from biped_gait_planner.core.timegrid import (first_index_at_or_after, grid_offset_ns,
                                              last_index_at_or_before, rate_fraction)
from biped_gait_planner.stream.streamer import CHUNK_SAMPLES, Segment, Streamer
import numpy as np
import pytest


@pytest.fixture(scope='module')
def plan():
    params = load_params(None, ['walk.num_steps:=1'])
    return plan_walk(params)


class Log:
    """Collect warnings and infos like an rclpy logger."""

    def __init__(self):
        self.warnings, self.infos = [], []

    def warning(self, text):
        self.warnings.append(text)

    def info(self, text):
        self.infos.append(text)


def _collector():
    got = []
    lock = threading.Lock()

    def emit(segment, k, stamp_ns):
        with lock:
            got.append((segment, k, stamp_ns, time.monotonic_ns()))
    return got, emit


@contextlib.contextmanager
def _playing(plan, rate_hz, **kwargs):
    """Yield ``(streamer, first, got)``: a streamer playing ``plan`` from 20 ms from now."""
    got, emit = _collector()
    streamer = Streamer(emit, **kwargs)
    streamer.start()
    try:
        first = Segment(plan, rate_hz, start_ns=time.time_ns() + 20_000_000)
        streamer.play(first)
        yield streamer, first, got
    finally:
        streamer.shutdown()


def test_grid_is_exact_integer_arithmetic():
    rate = rate_fraction(300.0)
    assert rate == Fraction(300)
    # 10 s at 300 Hz: exactly 3000 samples, stamp of sample 3000 exactly 10 s, no drift.
    assert grid_offset_ns(3000, rate) == 10_000_000_000
    offsets = [grid_offset_ns(k, rate) for k in range(3001)]
    steps = set(np.diff(offsets).tolist())
    assert steps <= {3_333_333, 3_333_334}
    assert first_index_at_or_after(10_000_000_000, rate) == 3000
    assert first_index_at_or_after(10_000_000_001, rate) == 3001
    assert first_index_at_or_after(0, rate) == 0
    # The largest index at or before an offset, for one offset or many (bag verify).
    assert last_index_at_or_before(10_000_000_000, rate) == 3000
    assert last_index_at_or_before(9_999_999_999, rate) == 2999
    many = np.array(offsets, dtype=np.int64)
    assert last_index_at_or_before(many, rate).tolist() == list(range(3001))
    assert last_index_at_or_before(many - 1, rate)[1:].tolist() == list(range(3000))


def test_precomputed_rows_leave_the_garbage_collectors_scans(plan):
    # The full collections hold the GIL the stream waits for: thousands of precomputed rows
    # must not make them longer (as lists they made them 12-40 ms per plan, measured). A
    # chunk is its sampled arrays: no Python object per row for a collection to scan.
    seg = Segment(plan, 1000.0, start_ns=1_000)
    seg.prepare_chunk(0)
    chunk = seg._chunks[0]
    assert all(isinstance(values, np.ndarray) and values.dtype == float for values in chunk)
    assert len(chunk[0]) == min(CHUNK_SAMPLES, seg.num_walk_samples)
    rows = [seg.row(k) for k in range(0, seg.last_walk_index, 97)]
    assert len(rows) > 10
    assert all(type(x) is float for row in rows for part in row for x in part)


def test_segment_rows_match_plan_sample(plan):
    seg = Segment(plan, 250.0, start_ns=1_000)
    k = np.array([0, 7, seg.last_walk_index])
    s = plan.sample(k / 250.0)
    for i, kk in enumerate(k.tolist()):
        pos, vel, jpos, jvel, jeff = seg.row(kk)
        np.testing.assert_allclose(pos, s.position[i], atol=1e-12)
        np.testing.assert_allclose(vel, s.velocity[i], atol=1e-12)
        np.testing.assert_allclose(jpos, s.joint_position[i], atol=1e-12)
        np.testing.assert_allclose(jvel, s.joint_velocity[i], atol=1e-12)
        np.testing.assert_allclose(jeff, s.joint_effort[i], atol=1e-9)
    # After the walk the final standing pose at rest.
    pos, vel, _, _, _ = seg.row(seg.last_walk_index + 1000)
    final = plan.sample(np.array([plan.duration_s]))
    np.testing.assert_allclose(pos, final.position[0], atol=1e-12)
    assert max(abs(v) for v in vel) < 1e-9
    assert seg.time_s(seg.last_walk_index) <= plan.duration_s + 1e-12
    assert seg.time_s(seg.last_walk_index + 1) > plan.duration_s - 1e-12


def test_stream_on_deadlines_without_gaps_or_duplicates(plan):
    with _playing(plan, 500.0) as (streamer, seg, got):
        start_ns = seg.start_ns
        time.sleep(0.6)
        before_stop_ns = time.time_ns()
        _, next_k, _ = streamer.stop()
        after_stop_ns = time.time_ns()
    ks = [k for _, k, _, _ in got]
    assert ks == list(range(len(ks)))
    assert next_k == len(ks)
    # Deadlines passed by the stop: every one published (a late one at once), none ahead of
    # its deadline; a busy machine may delay the last few by up to 0.2 s.
    due_before = (before_stop_ns - start_ns) * 500 // 1_000_000_000 + 1
    due_after = (after_stop_ns - start_ns) * 500 // 1_000_000_000 + 1
    assert due_before - 100 <= len(ks) <= due_after
    stamps = np.array([s for _, _, s, _ in got])
    assert set(np.diff(stamps).tolist()) == {2_000_000}
    # Each sample is published at (not before) its deadline.
    lateness = np.array([mono - streamer.mono_ns_of_stamp(s) for _, _, s, mono in got])
    assert lateness.min() >= 0
    snap = streamer.stats.snapshot()
    assert snap['published'] == len(ks)


def test_a_sample_published_more_than_one_period_late_is_counted_late(plan):
    """Lateness is taken once the sample is published: a slow publish makes it late."""
    slow = set(range(5, 200, 25))
    period_s = 1.0 / 200.0

    def emit(segment, k, stamp_ns):
        if k in slow:
            time.sleep(3 * period_s)  # the publish of this sample takes three periods
    streamer = Streamer(emit)
    streamer.start()
    try:
        seg = Segment(plan, 200.0, start_ns=time.time_ns() + 20_000_000)
        streamer.play(seg)
        deadline = time.monotonic() + 60.0
        while streamer.stats.published < 200 and time.monotonic() < deadline:
            time.sleep(0.01)
        streamer.stop()
    finally:
        streamer.shutdown()
    stats = streamer.stats
    assert stats.published >= 200
    assert all(stats.late_flags[k] for k in slow)
    assert stats.late >= len(slow) and stats.late == int(stats.late_flags.sum())
    assert stats.snapshot(recent=stats.published)['recent_late'] == stats.late
    assert seg.period_ns == pytest.approx(5e6)


def test_takeover_at_a_boundary_stamp_and_resume(plan):
    switches = []
    with _playing(plan, 200.0, on_switch=lambda old, new: switches.append((old, new))) as (
            streamer, first, got):
        start = first.start_ns
        second = Segment(plan, 200.0, start_ns=start + 202_500_000)  # between two samples
        assert streamer.schedule(second)
        time.sleep(0.45)
        late = Segment(plan, 200.0, start_ns=start)  # its first stamp has passed
        assert not streamer.schedule(late)
        active, next_k, _ = streamer.stop()
        n = len(got)
        assert active is second
        time.sleep(0.05)
        assert len(got) == n  # stopped: nothing more
        streamer.play(second, next_k)
        time.sleep(0.05)
        streamer.stop()
    assert switches == [(first, second)]
    old = [(k, s) for seg, k, s, _ in got if seg is first]
    new = [(k, s) for seg, k, s, _ in got if seg is second]
    assert [k for k, _ in old] == list(range(len(old)))
    assert old[-1][1] < second.start_ns <= old[-1][1] + 5_000_000
    assert [k for k, _ in new] == list(range(len(new)))
    assert new[0][1] == second.start_ns
    stamps = [s for _, _, s, _ in got]
    assert stamps[:n] == sorted(set(stamps[:n]))


def test_schedule_replaces_only_the_walk_it_names_while_it_waits(plan):
    with _playing(plan, 200.0) as (streamer, first, got):
        start = first.start_ns
        waiting = Segment(plan, 200.0, start_ns=start + 300_000_000)
        newer = Segment(plan, 200.0, start_ns=start + 250_000_000)
        assert streamer.schedule(waiting)
        assert not streamer.schedule(newer)  # another walk waits: it must be named
        assert not streamer.schedule(newer, replaces=first)
        assert streamer.position()[2] is waiting
        assert streamer.schedule(newer, replaces=waiting)
        assert streamer.position()[2] is newer
        time.sleep(0.4)  # newer has taken over: nothing waits
        late = Segment(plan, 200.0, start_ns=start + 900_000_000)
        assert not streamer.schedule(late, replaces=newer)
        assert streamer.position()[0] is newer and streamer.position()[2] is None
    assert {seg for seg, _, _, _ in got} == {first, newer}
    assert [s for seg, _, s, _ in got if seg is newer][0] == newer.start_ns


def test_realtime_priority_applied_when_permitted(plan):
    permitted = _fifo_permitted()
    if permitted is not True:
        pytest.skip(f'SCHED_FIFO not permitted here ({permitted}); see the fallback test')
    log = Log()
    streamer = Streamer(lambda *a: None, realtime_priority=10, logger=log)
    streamer.start()
    try:
        assert streamer.rt_applied
        assert streamer.policy_is_fifo()
        assert os.sched_getscheduler(streamer.native_id) == os.SCHED_FIFO
        assert os.sched_getparam(streamer.native_id).sched_priority == 10
        # Only the streaming thread: this (calling) thread keeps its normal policy.
        assert os.sched_getscheduler(threading.get_native_id()) != os.SCHED_FIFO
        assert 'SCHED_FIFO priority 10' in streamer.rt_status
        assert not log.warnings
    finally:
        streamer.shutdown()


SHIELD_SCRIPT = r"""
import json, os, threading, time
from biped_gait_planner.stream.streamer import Streamer
stop = threading.Event()
helper = threading.Thread(target=stop.wait)
helper.start()
streamer = Streamer(lambda *a: None, realtime_priority=10)
streamer.start()
shielded = streamer.shield()
late = threading.Thread(target=stop.wait)  # started after: inherits from its creator
late.start()
policy = {}
for name in os.listdir('/proc/self/task'):
    tid = int(name)
    policy[tid] = (os.sched_getscheduler(tid) == os.SCHED_FIFO,
                   os.sched_getparam(tid).sched_priority)
print(json.dumps({'shielded': shielded, 'stream': streamer.native_id, 'policy': policy,
                  'late': late.native_id, 'helper': helper.native_id}))
stop.set()
streamer.shutdown()
"""


def test_shield_puts_the_other_threads_at_fifo_1():
    if _fifo_permitted() is not True:
        pytest.skip('SCHED_FIFO not permitted here; see the fallback test')
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    out = subprocess.run([sys.executable, '-c', SHIELD_SCRIPT], env=env, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout.strip().splitlines()[-1])
    policy = {int(k): tuple(v) for k, v in data['policy'].items()}
    assert policy[data['stream']] == (True, 10)
    others = [v for k, v in policy.items() if k != data['stream']]
    assert data['shielded'] >= 3 and len(others) >= 4  # main, helper, prefetch, late
    assert all(v == (True, 1) for v in others), policy
    assert policy[data['late']] == (True, 1) and policy[data['helper']] == (True, 1)


def _fifo_permitted():
    """Return True if a thread of this process may take SCHED_FIFO, else the refusal."""
    probe = {}

    def try_fifo():
        try:
            os.sched_setscheduler(threading.get_native_id(), os.SCHED_FIFO, os.sched_param(1))
            probe['ok'] = True
        except OSError as exc:
            probe['ok'] = exc
    t = threading.Thread(target=try_fifo)
    t.start()
    t.join()
    return probe['ok']


def test_realtime_priority_refused_falls_back_with_one_warning(plan):
    calls = []

    def refuse(tid, policy, param):
        calls.append((tid, policy, param.sched_priority))
        raise PermissionError(1, 'Operation not permitted')

    log = Log()
    with _playing(plan, 200.0, realtime_priority=50, setscheduler=refuse, logger=log) as (
            streamer, _, got):
        time.sleep(0.2)
        streamer.stop()
    assert calls == [(streamer.native_id, os.SCHED_FIFO, 50)]
    assert not streamer.rt_applied
    assert 'refused' in streamer.rt_status
    assert len(log.warnings) == 1
    text = log.warnings[0]
    assert 'stream.realtime_priority = 50' in text and 'rtprio' in text
    assert 'CAP_SYS_NICE' in text and 'sched_rt_runtime_us' in text
    assert len(got) >= 30  # streams at normal priority
    assert not streamer.policy_is_fifo()
