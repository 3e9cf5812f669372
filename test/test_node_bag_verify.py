"""
Node -> bag -> ``biped_gait verify``, end to end (issue 14).

The node runs as its own process and records; this process plans one walk over ``~/plan``,
receives its ``~/setpoints`` and ``~/joint_setpoints``, waits until the walk's bag is closed
and runs ``biped_gait verify`` on it as a subprocess: exit 0. The received samples equal a walk
re-planned here with the core (positions and velocities, Cartesian and joint), and every sample
the bag holds was received on both topics (none lost). A copy of the bag with one recorded
velocity changed (the messages rewritten, every other byte and the custom data as recorded)
must fail verify with exit 1 naming the topic, the sample and the channel.
"""

import dataclasses
from pathlib import Path
import subprocess
import sys

from biped_gait_planner.bag.reader import BagReader
from biped_gait_planner.bag.recorder import BagRecorder
from biped_gait_planner.core.legs import JOINT_NAMES
from biped_gait_planner.core.params import load_params
from biped_gait_planner.core.planner import plan_walk
from biped_gait_planner.core.walk import CARTESIAN_CHANNELS
from harness.node import (caught_up, Client, stamp_ns, start_node, stop_node, TABLE1,
                          wait_for)
from nav_msgs.srv import GetPlan
import numpy as np
import pytest
from sensor_msgs.msg import JointState

NODE = '/gait_planner'
RATE_HZ = 200.0
# The sagittal walk whatever walk.lateral's default (test_node_ros_3d.py verifies 3D bags).
OVERRIDES = {'stream.rate_hz': RATE_HZ, 'walk.num_steps': 2, 'walk.plan_on_startup': False,
             'record.tail_s': 0.3, 'walk.lateral': False}
START_X_M, GOAL_X_M = 0.0, 0.9
SETPOINTS = f'{NODE}/setpoints'
JOINTS = f'{NODE}/joint_setpoints'
HIP_X = CARTESIAN_CHANNELS.index('hip_x')
#: The sample of ~/setpoints changed in the tampered copy (mid-walk) and by how much (m/s).
TAMPERED_INDEX, TAMPERED_CHANNEL, TAMPER_MPS = 150, 'hip_x', 1e-4


def _biped_gait():
    script = Path(sys.executable).with_name('biped_gait')
    return [str(script)] if script.exists() else [sys.executable, '-m',
                                                  'biped_gait_planner.cli.main']


def _verify(bag):
    return subprocess.run(_biped_gait() + ['verify', str(bag)], capture_output=True, text=True,
                          timeout=300)


@pytest.fixture(scope='module')
def walk(ros_env_module, tmp_path_factory):
    """Start a recording node, plan one walk; return its bag and the samples received."""
    bags = tmp_path_factory.mktemp('bags')
    log = tmp_path_factory.mktemp('node_log') / 'node.log'
    proc = start_node(ros_env_module, dict(OVERRIDES, **{'record.directory': str(bags)}), log)
    client = Client(ros_env_module, 'bag_verify_client')
    try:
        cart = client.subscribe(JointState, SETPOINTS, 5000)
        joints = client.subscribe(JointState, JOINTS, 5000)
        # Nothing streams before the first walk (walk.plan_on_startup false): wait until both
        # topics have their publisher.
        if not client.wait_for_publishers((SETPOINTS, JOINTS)):
            pytest.fail('node did not start: ' + log.read_text()[-3000:])
        assert not list(bags.iterdir()), 'a bag before any walk was planned'
        req = GetPlan.Request()
        req.start.header.frame_id = req.goal.header.frame_id = 'odom'
        req.start.pose.position.x, req.goal.pose.position.x = START_X_M, GOAL_X_M
        req.start.pose.orientation.w = req.goal.pose.orientation.w = 1.0
        # A sequential request of a standing node is planned at the first ask.
        path = client.call(GetPlan, f'{NODE}/plan', req).plan
        assert path.poses, log.read_text()[-3000:]
        start_ns = stamp_ns(path)

        def closed():
            return [p for p in bags.iterdir() if (p / 'metadata.yaml').exists()]
        assert wait_for(lambda: closed() and 'closed (walk done)' in log.read_text(), 120.0,
                        step=0.2), log.read_text()[-3000:]
        (folder,) = closed()
        recorded = _recorded_stamps(folder)
        # The samples of the walk and after it, received in this process: past 3 s and past
        # the last recorded sample, on both topics.
        until = max([start_ns + 3_000_000_000] + [max(s) for s in recorded.values()])
        assert wait_for(lambda: stamp_ns(cart[-1]) > until and stamp_ns(joints[-1]) > until,
                        30.0), (len(cart), len(joints))
        # Each ~/setpoints sample copied has its ~/joint_setpoints twin (published after it).
        cart_got, joints_got = caught_up(client, cart, joints)
        yield {'bag': folder, 'start_ns': start_ns, 'cart': cart_got, 'joints': joints_got,
               'recorded': recorded, 'log': log}
    finally:
        stop_node(proc, client)


def _recorded_stamps(bag: Path) -> dict:
    """Return the stamps (ns) of the samples recorded in ``bag``, per streamed topic."""
    stamps = {SETPOINTS: [], JOINTS: []}
    with BagReader(bag) as reader:
        for topic, _, msg in reader.messages(topics=set(stamps)):
            stamps[topic].append(stamp_ns(msg))
    return stamps


def test_verify_passes_the_bag_the_node_recorded(walk):
    res = _verify(walk['bag'])
    assert res.returncode == 0, (res.stdout, res.stderr)
    assert res.stdout.startswith(f'PASS {walk["bag"]}: '), res.stdout
    with BagReader(walk['bag']) as bag:
        topics = bag.topics
    # The walk's whole stream is in the bag: at least its samples on both topics.
    for topic in (SETPOINTS, JOINTS):
        assert topics[topic].message_count >= 0.9 * RATE_HZ * 2.0, (topic, topics[topic])


def _rewrite(src, dst_dir, change=None):
    """
    Copy bag ``src`` into a new bag under ``dst_dir``.

    ``change(topic, index, msg)`` returns a replacement of the deserialised message, or None.
    """
    with BagReader(src) as bag:
        custom, topics = bag.custom_data, bag.topics
        store = bag.typestore
        rec = BagRecorder(dst_dir, custom_data=custom, prefix='copy')
        for name, meta in topics.items():
            rec.add_topic(name, meta.msgtype, meta.qos)
        counts = {}
        for topic, log_ns, data in bag.messages(raw=True):
            index = counts[topic] = counts.get(topic, -1) + 1
            if change is not None:
                msgtype = topics[topic].msgtype
                new = change(topic, index, store.deserialize_cdr(data, msgtype))
                if new is not None:
                    data = store.serialize_cdr(new, msgtype)
            assert rec.write(topic, log_ns, bytes(data))
    info = rec.close()
    assert info.dropped == 0
    return rec.path


def test_an_untouched_copy_verifies_and_a_tampered_copy_fails_naming_the_sample(walk,
                                                                                tmp_path):
    # The copying itself keeps the bag good (so what fails below is the changed value).
    copy = _rewrite(walk['bag'], tmp_path / 'same')
    res = _verify(copy)
    assert res.returncode == 0, (res.stdout, res.stderr)
    seen = {}
    col = CARTESIAN_CHANNELS.index(TAMPERED_CHANNEL)

    def change(topic, index, msg):
        if topic != SETPOINTS or index != TAMPERED_INDEX:
            return None
        seen['stamp'] = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        seen['original'] = float(msg.velocity[col])
        velocity = np.array(msg.velocity, dtype=np.float64)
        velocity[col] += TAMPER_MPS
        return dataclasses.replace(msg, velocity=velocity)
    tampered = _rewrite(walk['bag'], tmp_path / 'tampered', change)
    assert seen, 'the bag has no sample to change'
    # The changed sample lies inside the walk (the hip moves there): a real walk sample.
    assert abs(seen['original']) > 0.01, seen
    res = _verify(tampered)
    assert res.returncode == 1, (res.stdout, res.stderr)
    out = res.stdout + res.stderr
    assert out.startswith(f'FAIL {tampered}: 1 of '), out
    assert f'{SETPOINTS} sample {TAMPERED_INDEX} (stamp {seen["stamp"]} ns' in out, out
    assert f'{TAMPERED_CHANNEL} velocity' in out, out


def test_received_samples_equal_the_walk_replanned_with_the_core(walk):
    """Cartesian and joint positions and velocities, at every received stamp of the walk."""
    params = load_params(TABLE1).with_overrides({'walk.num_steps': 2, 'walk.lateral': False,
                                                 'stream.rate_hz': RATE_HZ})
    plan = plan_walk(params, start_x_m=START_X_M, goal_x_m=GOAL_X_M)
    start_ns = walk['start_ns']
    # No sample lost: every one the node recorded (the bag: what it published, both topics
    # alike) was received here.
    recorded = walk['recorded']
    assert recorded[SETPOINTS][0] == start_ns and recorded[SETPOINTS] == recorded[JOINTS], \
        {topic: (len(s), s[:2], s[-2:]) for topic, s in recorded.items()}
    for topic, msgs in ((SETPOINTS, walk['cart']), (JOINTS, walk['joints'])):
        lost = sorted(set(recorded[topic]) - {stamp_ns(m) for m in msgs})
        assert not lost, (f'{topic}: {len(lost)} of the {len(recorded[topic])} recorded '
                          f'samples not received (first {lost[:3]})')
    joints = {stamp_ns(m): m for m in walk['joints']}
    msgs = [m for m in walk['cart'] if stamp_ns(m) >= start_ns]
    stamps = np.array([stamp_ns(m) for m in msgs], dtype=np.int64)
    assert stamps[0] == start_ns and set(np.diff(stamps).tolist()) == {int(1e9 / RATE_HZ)}
    t = (stamps - start_ns) * 1e-9
    assert t[-1] > plan.duration_s + 0.5  # the walk and standing after it
    expect = plan.sample(t)
    pairs = [joints[s] for s in stamps.tolist()]
    checks = {
        'setpoints position': (np.array([m.position for m in msgs]), expect.position,
                               CARTESIAN_CHANNELS),
        'setpoints velocity': (np.array([m.velocity for m in msgs]), expect.velocity,
                               CARTESIAN_CHANNELS),
        'joint_setpoints position': (np.array([m.position for m in pairs]),
                                     expect.joint_position, JOINT_NAMES),
        'joint_setpoints velocity': (np.array([m.velocity for m in pairs]),
                                     expect.joint_velocity, JOINT_NAMES),
    }
    for what, (got, want, names) in checks.items():
        assert got.shape == want.shape, (what, got.shape, want.shape)
        off = np.abs(got - want) > 1e-9 * (1.0 + np.abs(want))
        if off.any():
            r, c = np.argwhere(off)[0]
            pytest.fail(f'{what} of {names[c]} at t = {t[r]:.6f} s: streamed {got[r, c]!r}, '
                        f'planned {want[r, c]!r} ({int(off.sum())} values off)')
    # The velocities compared are a walk's, not a standing robot's.
    assert np.abs(expect.velocity[:, HIP_X]).max() > 0.1
    assert np.abs(expect.joint_velocity).max() > 0.5
