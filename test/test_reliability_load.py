"""
The 1 kHz stream under full CPU load (issue 5).

Two busy-loop processes (bounded, stopped by the test) keep both cores busy while the node
streams at 1 kHz and records. Every sample is published (the bag, written after each publish,
has every stamp of the grid; a subscriber in this process, reading only the stamps, sees them
too), and /diagnostics
reports the lateness, over the whole run and over the last 10 s.
"""

from pathlib import Path
import signal
import time

from diagnostic_msgs.msg import DiagnosticArray
from harness.reliability import (Client, grid_gaps, Hog, NODE, stamp_ns, start_node,
                                 wait_for)
import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores
from sensor_msgs.msg import JointState

STORE = get_typestore(Stores.ROS2_JAZZY)
RATE_HZ = 1000.0
PERIOD_NS = 1_000_000
LOAD_S = 6.0


def test_1khz_under_full_cpu_load(ros_env, tmp_path):
    bags = tmp_path / 'bags'
    log = tmp_path / 'node.log'
    proc = start_node(ros_env, {'stream.rate_hz': RATE_HZ, 'walk.num_steps': 40,
                                'record.directory': str(bags)}, log)
    client = Client(ros_env, 'load_client')
    hog = None
    try:
        cart = client.subscribe_stamps(JointState, f'{NODE}/setpoints', 20000)
        diags = client.subscribe(DiagnosticArray, '/diagnostics', 100)
        assert wait_for(lambda: len(cart) > 1000, 30.0), log.read_text()[-2000:]
        hog = Hog(LOAD_S + 5.0)
        time.sleep(0.5)
        load_start_ns = time.time_ns()
        time.sleep(LOAD_S)
        load_end_ns = time.time_ns()
        hog.stop()
        hog = None
        # The subscriber catches up (on a busy machine it can lag seconds behind the stream)
        # before the node stops: what it had not received then is never delivered.
        now_ns = time.time_ns()
        assert wait_for(lambda: cart and cart[-1] >= now_ns, 60.0)
        proc.send_signal(signal.SIGINT)
        assert proc.wait(30) == 0
        time.sleep(0.5)
        seen = list(cart)
        # The samples and statuses stamped while loaded (read now: delivery lags on a busy
        # machine, and the 1 Hz diagnostics timer may fire late).
        window = [s for s in seen if load_start_ns <= s < load_end_ns]
        loaded_diags = [m for m in diags if load_start_ns <= stamp_ns(m) < load_end_ns]
    finally:
        if hog is not None:
            hog.stop()
        client.close()
        if proc.poll() is None:
            proc.kill()
    # The node published every sample of the grid (the bag records each one after publishing).
    folders = [p for p in bags.iterdir() if p.is_dir()]
    assert len(folders) == 1
    with AnyReader([Path(folders[0])], default_typestore=STORE) as reader:
        conns = [c for c in reader.connections if c.topic == f'{NODE}/setpoints']
        recorded = np.array([t for _, t, _ in reader.messages(connections=conns)], np.int64)
    d = np.diff(recorded)
    assert np.all(d == PERIOD_NS), f'{int(np.sum(d != PERIOD_NS))} gaps in the bag'
    # The subscriber saw every sample published under load, none twice; and, from the first
    # it saw (discovery takes seconds on a busy machine: the stream starts before) to the last
    # (the node stops with samples in flight), every one.
    assert len(window) >= 0.95 * RATE_HZ * LOAD_S
    assert grid_gaps(window, PERIOD_NS) == (0, 0)
    assert seen == recorded[(recorded >= seen[0]) & (recorded <= seen[-1])].tolist()
    # Lateness is reported under load, over the whole run and over the last 10 s.
    values = [{kv.key: kv.value for kv in m.status[0].values} for m in loaded_diags]
    assert len(values) >= 1
    last = values[-1]
    recent_p99 = max(float(v['recent_p99_lateness_ms']) for v in values)
    print(f'\n1 kHz under load: {len(window)} samples in {LOAD_S} s, p99 lateness '
          f'{float(last["p99_lateness_ms"]):.3f} ms (last 10 s: {recent_p99:.3f} ms), max '
          f'{float(last["max_lateness_ms"]):.3f} ms, late {last["late_samples"]}, '
          f'recording dropped {last["recording_dropped"]}')
    assert float(last['recent_window_s']) == 10.0
    assert last['recording_dropped'] == '0'
