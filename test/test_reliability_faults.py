"""
Faults and resource bounds of a recording node (issue 5).

- SIGKILL mid-walk: ``biped_gait recover BAG`` (the CLI) salvages every message older than one
  second into a readable bag and says how many.
- A full disk (a 256 KiB tmpfs) or the size limit ``record.max_bag_bytes`` mid-walk: recording
  stops with a logged error, /diagnostics reports it, the stream goes on without a gap.
- ``record.directory`` with ``..`` resolves and bags stay inside it; existing
  ``gait_planner_*`` folders are never overwritten; ``record.*`` cannot change at run time.
"""

import datetime
from pathlib import Path
import re
import shutil
import signal
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from harness.reliability import (Client, NODE, param_msg, Services, stamp_gaps, stamp_ns,
                                 start_node, wait_for)
import pytest
from rcl_interfaces.srv import SetParameters
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores
from sensor_msgs.msg import JointState

STORE = get_typestore(Stores.ROS2_JAZZY)
ROOT = Path(__file__).resolve().parents[1]


def _biped_gait():
    script = Path(sys.executable).with_name('biped_gait')
    return [str(script)] if script.exists() else [sys.executable, '-m',
                                                  'biped_gait_planner.cli.main']


def _run(env, tmp_path, overrides, name='node.log'):
    proc = start_node(env, overrides, tmp_path / name)
    client = Client(env, 'fault_client')
    cart = client.subscribe(JointState, f'{NODE}/setpoints', 20000)
    diags = client.subscribe(DiagnosticArray, '/diagnostics', 100)
    if not wait_for(lambda: len(cart) > 50, 30.0):
        proc.kill()
        client.close()
        pytest.fail('node did not stream: ' + (tmp_path / name).read_text()[-3000:])
    return proc, client, cart, diags


def _stop(proc, client):
    client.close()
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            proc.kill()


def _diag(diags, timeout=3.0):
    n = len(diags)
    wait_for(lambda: len(diags) > n, timeout)
    return {kv.key: kv.value for kv in diags[-1].status[0].values}, diags[-1].status[0]


def _setpoint_stamps(bag):
    with AnyReader([Path(bag)], default_typestore=STORE) as reader:
        conns = [c for c in reader.connections if c.topic == f'{NODE}/setpoints']
        return [stamp for _, stamp, _ in reader.messages(connections=conns)]


def test_sigkill_then_recover_through_the_cli(ros_env, tmp_path):
    bags = tmp_path / 'bags'
    proc, client, cart, _ = _run(ros_env, tmp_path, {
        'stream.rate_hz': 500.0, 'walk.num_steps': 20, 'record.directory': str(bags)})
    try:
        time.sleep(2.5)
        kill_ns = time.time_ns()
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        seen = [stamp_ns(m) for m in cart]
    finally:
        _stop(proc, client)
    folders = [p for p in bags.iterdir() if p.is_dir()]
    assert len(folders) == 1 and not (folders[0] / 'metadata.yaml').exists()
    res = subprocess.run(_biped_gait() + ['recover', str(folders[0])], capture_output=True,
                         text=True, timeout=120, cwd=str(ROOT))
    assert res.returncode == 0, res.stderr
    m = re.search(r'recovered (\d+) messages', res.stdout + res.stderr)
    assert m, res.stdout + res.stderr
    out = folders[0].with_name(folders[0].name + '_recovered')
    with Reader(out) as reader:  # closed and readable
        total = sum(c.msgcount for c in reader.connections)
    assert int(m.group(1)) == total
    stamps = _setpoint_stamps(out)
    # Every sample older than one second before the kill is there, in order, no gap.
    old = [s for s in seen if s < kill_ns - 1_000_000_000]
    assert len(old) > 500
    # The subscriber may have joined after the first samples: compare from its first one.
    assert old[0] in stamps
    first = stamps.index(old[0])
    assert stamps[first:first + len(old)] == old
    assert stamp_gaps([_Stamped(s) for s in stamps], 2_000_000) == (0, 0)


class _Stamped:

    def __init__(self, ns):
        self.header = type('H', (), {})()
        self.header.stamp = type('T', (), {'sec': ns // 10**9, 'nanosec': ns % 10**9})()


def _mount_tmpfs(path, size):
    path.mkdir()
    try:
        res = subprocess.run(['mount', '-t', 'tmpfs', '-o', f'size={size}', 'tmpfs', str(path)],
                             capture_output=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return res.returncode == 0


@pytest.mark.parametrize('fault', ['disk_full', 'size_limit'])
def test_recording_fault_mid_walk_keeps_streaming(fault, ros_env, tmp_path):
    bags = tmp_path / 'bags'
    overrides = {'stream.rate_hz': 200.0, 'walk.num_steps': 40, 'record.directory': str(bags)}
    mounted = False
    if fault == 'disk_full':
        mounted = _mount_tmpfs(bags, '256k')
        if not mounted:
            pytest.skip('cannot mount a tmpfs here (not root?); the size limit case covers it')
    else:
        overrides['record.max_bag_bytes'] = 60000
    try:
        proc, client, cart, diags = _run(ros_env, tmp_path, overrides)
        try:
            log = tmp_path / 'node.log'
            assert wait_for(lambda: 'recording of walk' in log.read_text(), 40.0), \
                log.read_text()[-2000:]
            n = len(cart)
            time.sleep(2.0)
            values, status = _diag(diags)
            window = list(cart[n:])
        finally:
            _stop(proc, client)
        text = log.read_text()
        assert ('No space left' in text) if fault == 'disk_full' else ('size limit' in text)
        assert 'streaming goes on' in text
        assert values['recording'].startswith('error:')
        assert int(values['recording_errors']) >= 1 and status.level != b'\x00'
        assert 'recording problems' in status.message
        assert len(window) >= 350 and stamp_gaps(window, 5_000_000) == (0, 0)
        assert proc.returncode == 0
    finally:
        if mounted:
            subprocess.run(['umount', '-l', str(bags)], capture_output=True, timeout=10)


def test_bags_stay_in_their_folder_and_never_overwrite(ros_env, tmp_path):
    bags = tmp_path / 'bags'
    bags.mkdir()
    # Existing bags, named as the node would name its bags in the next seconds.
    now = datetime.datetime.now()
    existing = []
    for dt in range(0, 40):
        stamp = (now + datetime.timedelta(seconds=dt)).strftime('%Y%m%dT%H%M%S')
        folder = bags / f'gait_planner_{stamp}_walk0001'
        folder.mkdir(exist_ok=True)
        (folder / 'keep.txt').write_text(folder.name)
        existing.append(folder)
    (tmp_path / 'sub').mkdir()
    directory = str(tmp_path / 'sub' / '..' / 'bags')
    proc, client, cart, _ = _run(ros_env, tmp_path, {
        'stream.rate_hz': 100.0, 'walk.num_steps': 1, 'record.directory': directory})
    services = Services(client)
    try:
        for name, value in (('record.directory', str(tmp_path / 'elsewhere')),
                            ('record.directory', '../../escape'), ('record.storage', 'sqlite3'),
                            ('record.max_bag_bytes', 1)):
            res, _ = services.call(SetParameters, 'set_parameters',
                                   SetParameters.Request(parameters=[param_msg(name, value)]))
            assert not res.results[0].successful
            assert res.results[0].reason.startswith(f'{name} = ')
            assert 'read-only' in res.results[0].reason
        time.sleep(2.5)
    finally:
        _stop(proc, client)
    for folder in existing:  # untouched
        assert sorted(p.name for p in folder.iterdir()) == ['keep.txt']
    new = [p for p in bags.iterdir() if p.is_dir() and p not in existing]
    assert len(new) >= 1
    for p in new:
        assert p.parent.resolve() == bags.resolve()
        assert re.fullmatch(r'gait_planner_\d{8}T\d{6}_walk0001_\d{4}', p.name)  # a serial:
        assert int(p.name[-4:]) >= 2  # the name without one was taken
        with Reader(p) as reader:
            assert sum(c.msgcount for c in reader.connections) > 0
    assert not (tmp_path / 'elsewhere').exists() and not (tmp_path / 'sub' / 'bags').exists()
    shutil.rmtree(bags)
