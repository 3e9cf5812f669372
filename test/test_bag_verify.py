"""
Tests of verify_bag on bags of real planned walks, written the way the node writes them.

The bag is recorded with BagRecorder from the node's own sample source (the streamer's
``Segment``: vectorised ``plan.sample`` on the exact stamp grid), as JointState CDR bytes packed
by ``JointStateTemplate`` with the node's custom data keys; then one value (or one stamp) is
changed in a copy and verify must name exactly that sample. ``biped_gait verify BAG...`` is run
as a process on several such bags (one good and one tampered, or what is no bag at all).
"""

import dataclasses
import json
import os
from pathlib import Path
import subprocess
import sys

from biped_gait_planner.bag import recorder as recorder_module
from biped_gait_planner.bag.convert import JointStateTemplate
from biped_gait_planner.bag.errors import BagReadError
from biped_gait_planner.bag.keys import (KEY_PARAMS, KEY_RATE, KEY_REQUEST, KEY_SUMMARY,
                                         KEY_VERSION, KEY_WALK_START, LEGACY_KEYS)
from biped_gait_planner.bag.qos import QosSpec
from biped_gait_planner.bag.reader import BagReader
from biped_gait_planner.bag.recorder import BagRecorder
from biped_gait_planner.bag.verify import verify_bag
from biped_gait_planner.bag.verify_many import BagVerdict, verify_bags, VerifyReport
from biped_gait_planner.core.legs import JOINT_NAMES
from biped_gait_planner.core.legs3d import JOINT_NAMES_3D
from biped_gait_planner.core.params import load_params, PAPER_SCHEDULE
from biped_gait_planner.core.planner import plan_walk
from biped_gait_planner.core.walk import CARTESIAN_CHANNELS
from biped_gait_planner.stream.streamer import Segment
import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
SETPOINTS = '/gait_planner/setpoints'
JOINTS = '/gait_planner/joint_setpoints'
TRAJECTORY = '/gait_planner/trajectory'
START_NS = 1_800_000_000_123_456_789
#: The parameters of the 3D walk (issue 15), which older requests do not have.
LATERAL_NAMES = ('walk.lateral', 'foot.width_m', 'zmp.margin_y_m')


@pytest.fixture(scope='module')
def plan():
    """Return a 2-step sagittal walk with the Table I parameters."""
    params = load_params(ROOT / 'config' / 'table1.yaml').with_overrides(
        {'walk.num_steps': 2, 'walk.lateral': False})
    return plan_walk(params)


@pytest.fixture(scope='module')
def plan3d():
    """Return the same walk in 3D (walk.lateral: twelve channels, twelve joints)."""
    params = load_params(ROOT / 'config' / 'table1.yaml').with_overrides(
        {'walk.num_steps': 2, 'walk.lateral': True})
    return plan_walk(params)


def trajectory(plan, start_ns, count=50):
    """Return an rclpy JointTrajectory of the plan (time_from_start rounded to 1 ns)."""
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    msg = JointTrajectory()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(start_ns, 10**9)
    msg.joint_names = list(plan.joint_names)
    times = np.linspace(0.0, plan.duration_s, count) + 1e-4 / 3  # not on a ns grid
    s = plan.sample(times)
    for i, t in enumerate(times):
        point = JointTrajectoryPoint()
        point.positions = s.joint_position[i].tolist()
        point.velocities = s.joint_velocity[i].tolist()
        point.accelerations = s.joint_acceleration[i].tolist()
        point.effort = s.joint_effort[i].tolist()
        point.time_from_start.sec, point.time_from_start.nanosec = divmod(int(round(t * 1e9)),
                                                                          10**9)
        msg.points.append(point)
    return msg


def record_walk(directory, plan, rate_hz=250.0, extra_s=0.2, alter=None, custom=None,
                channels=None, efforts=True):
    """
    Record the walk as the node does; ``alter(topic, k, stamp, pos, vel, effort)`` may change one.

    ``alter`` gets the joints' efforts on the joint topic (none on the Cartesian); with
    ``efforts`` False the joints are recorded without them, as the node did before SPEC 16.
    """
    seg = Segment(plan, rate_hz, start_ns=START_NS)
    data = {
        KEY_PARAMS: plan.params.to_yaml(),
        KEY_REQUEST: yaml.safe_dump(plan.request, sort_keys=False),
        KEY_WALK_START: str(START_NS),
        KEY_RATE: repr(float(rate_hz)),
    }
    data.update(custom or {})
    rec = BagRecorder(directory, custom_data=data)
    rec.add_topic(SETPOINTS, 'sensor_msgs/msg/JointState', QosSpec())
    rec.add_topic(JOINTS, 'sensor_msgs/msg/JointState', QosSpec())
    rec.add_topic(TRAJECTORY, 'trajectory_msgs/msg/JointTrajectory',
                  QosSpec('reliable', 'transient_local', 1))
    rec.write(TRAJECTORY, START_NS, trajectory(plan, START_NS))
    cart = JointStateTemplate('odom', plan.channels if channels is None else channels)
    joints = JointStateTemplate('odom', plan.joint_names, effort=efforts)
    total = seg.num_walk_samples + int(extra_s * rate_hz)
    for c in range(seg.num_chunks):
        seg.prepare_chunk(c)
        for k in range(c * 4096, min((c + 1) * 4096, total)):
            pos, vel, jpos, jvel, jeff = [list(x) for x in seg.row(k)]
            stamp = seg.stamp_ns(k)
            if alter is not None:
                stamp = alter(SETPOINTS, k, stamp, pos, vel)
            rec.write(SETPOINTS, stamp, cart.pack(stamp, pos, vel))
            stamp = seg.stamp_ns(k)
            if alter is not None:
                stamp = alter(JOINTS, k, stamp, jpos, jvel, jeff)
            rec.write(JOINTS, stamp, joints.pack(stamp, jpos, jvel, jeff if efforts else ()))
    for k in range(max(seg.num_walk_samples, 4096 * seg.num_chunks), total):
        pos, vel, jpos, jvel, jeff = [list(x) for x in seg.row(k)]
        stamp = seg.stamp_ns(k)
        rec.write(SETPOINTS, stamp, cart.pack(stamp, pos, vel))
        rec.write(JOINTS, stamp, joints.pack(stamp, jpos, jvel, jeff if efforts else ()))
    info = rec.close(summary=plan.summary)
    assert info.dropped == 0
    return rec.path, total


def test_a_bag_of_the_first_release_still_verifies(tmp_path):
    """Its foot pitch was ``<side>_ankle_pitch``; it knew no hip.mode (the offsets hip)."""
    params = load_params(ROOT / 'config' / 'table1.yaml').with_overrides({
        'walk.num_steps': 2, 'hip.mode': 'offsets', 'walk.allow_infeasible': True,
        'zmp.model': 'point', 'walk.lateral': False, 'timing.contact_overlap_s': 0.0})
    plan = plan_walk(params)
    old = dict(plan.request)
    new_names = ('hip.mode', 'walk.allow_infeasible', 'zmp.margin_m', 'zmp.min_margin_m',
                 'step.max_length_m', 'record.tail_s', 'timing.contact_overlap_s') + LATERAL_NAMES
    old['params'] = {k: v for k, v in plan.request['params'].items() if k not in new_names}
    old_channels = [n.replace('foot_pitch', 'ankle_pitch') for n in CARTESIAN_CHANNELS]
    assert old_channels[2] == 'left_ankle_pitch'
    bag, total = record_walk(tmp_path, plan, channels=old_channels,
                             custom={KEY_REQUEST: yaml.safe_dump(old, sort_keys=False)})
    result = verify_bag(bag)
    assert result.ok, result.describe()
    assert result.samples_by_topic[SETPOINTS] == total
    assert result.largest_by_topic[SETPOINTS] < 1e-12
    # a name that was never a channel is still named as a difference
    bag2, _ = record_walk(tmp_path / 'other', plan, channels=['x'] + old_channels[1:],
                          custom={KEY_REQUEST: yaml.safe_dump(old, sort_keys=False)})
    assert not verify_bag(bag2).ok


def test_a_bag_of_the_second_release_still_verifies(tmp_path):
    """It knew no contact overlap (the paper's schedule) and had zmp.tolerance_m."""
    params = load_params(ROOT / 'config' / 'table1.yaml').with_overrides({
        'walk.num_steps': 2, 'walk.lateral': False, **PAPER_SCHEDULE})
    plan = plan_walk(params)
    old = dict(plan.request)
    old['params'] = {k: v for k, v in plan.request['params'].items()
                     if k not in ('timing.contact_overlap_s', 'zmp.min_margin_m')}
    old['params']['zmp.tolerance_m'] = 0.005
    bag, total = record_walk(tmp_path, plan,
                             custom={KEY_REQUEST: yaml.safe_dump(old, sort_keys=False)})
    result = verify_bag(bag)
    assert result.ok, result.describe()
    assert result.samples_by_topic[SETPOINTS] == total


@pytest.mark.parametrize('keys', ['both', 'legacy only'])
def test_bags_with_the_old_version_and_summary_keys_still_verify(tmp_path, plan, monkeypatch,
                                                                 keys):
    """
    Bags of the recorder before ``bag/keys.py``: its own ``package_version`` and ``summary``.

    ``both``: the node's ``gait_planner.version`` and ``gait_planner.summary`` too (two versions
    and two summaries, as every bag had); ``legacy only``: none of the node's.
    """
    for name, legacy in LEGACY_KEYS.items():
        constant = {KEY_VERSION: 'KEY_VERSION', KEY_SUMMARY: 'KEY_SUMMARY'}[name]
        monkeypatch.setattr(recorder_module, constant, legacy)
    custom = {KEY_VERSION: '0.2.0', KEY_SUMMARY: json.dumps(plan.summary)} \
        if keys == 'both' else {}
    bag, total = record_walk(tmp_path, plan, custom=custom)
    with BagReader(bag) as reader:
        stored = reader.custom_data
    assert set(LEGACY_KEYS.values()) <= set(stored)
    assert (KEY_VERSION in stored) == (KEY_SUMMARY in stored) == (keys == 'both')
    result = verify_bag(bag)
    assert result.ok, result.describe()
    assert result.samples_by_topic == {SETPOINTS: total, JOINTS: total, TRAJECTORY: 50}


def test_a_bag_has_one_version_and_one_summary(tmp_path, plan):
    bag, _ = record_walk(tmp_path, plan)
    with BagReader(bag) as reader:
        stored = reader.custom_data
    assert not set(LEGACY_KEYS.values()) & set(stored)
    assert json.loads(stored[KEY_SUMMARY]) == plan.summary
    assert KEY_VERSION in stored


def test_verify_passes_an_honest_bag(tmp_path, plan):
    bag, total = record_walk(tmp_path, plan)
    result = verify_bag(bag)
    assert result.ok, result.describe()
    assert result.samples_by_topic == {SETPOINTS: total, JOINTS: total, TRAJECTORY: 50}
    assert result.samples_compared == 2 * total + 50
    assert result.values_compared == total * (2 * 9 + 3 * 6) + 50 * 3 * 6
    # The streams sample the plan at the very times verify uses: equal to a few ulps.
    assert result.largest_by_topic[SETPOINTS] < 1e-14
    assert result.largest_by_topic[JOINTS] < 1e-12   # efforts of ~20 N m: a few ulps
    # Trajectory times are rounded to 1 ns: within that, not beyond.
    assert 0.0 < result.largest_by_topic[TRAJECTORY] < 1e-6
    assert result.largest_deviation == result.largest_by_topic[TRAJECTORY]
    assert result.first_difference is None
    assert result.describe().startswith('PASS ')
    # Standing after the walk: the final pose, zero velocity (the clamp of plan.sample).
    assert total * 1.0 / 250.0 > plan.duration_s


@pytest.mark.parametrize('topic, k, channel, which', [
    (SETPOINTS, 300, 'hip_z', 'position'),
    (JOINTS, 123, 'right_knee_pitch', 'velocity'),
])
def test_verify_names_the_changed_sample(tmp_path, plan, topic, k, channel, which):
    names = CARTESIAN_CHANNELS if topic == SETPOINTS else JOINT_NAMES
    col = names.index(channel)
    seen = {}

    def alter(t, i, stamp, pos, vel, effort=None):
        if t == topic and i == k:
            values = pos if which == 'position' else vel
            seen['original'] = values[col]
            values[col] += 1e-6
            seen['stamp'] = stamp
        return stamp

    bag, _ = record_walk(tmp_path, plan, alter=alter)
    result = verify_bag(bag)
    assert not result.ok
    assert result.differing_values == 1
    diff = result.first_difference
    assert (diff.topic, diff.index, diff.channel, diff.field) == (topic, k, channel, which)
    assert diff.stamp_ns == seen['stamp']
    assert diff.recorded == seen['original'] + 1e-6
    assert diff.expected == pytest.approx(seen['original'], abs=1e-15)
    assert diff.deviation == pytest.approx(1e-6, rel=1e-6)
    assert result.largest_deviation == pytest.approx(1e-6, rel=1e-6)
    text = result.describe()
    assert text.startswith('FAIL ') and f'{topic} sample {k}' in text and channel in text


def test_verify_names_a_changed_effort_and_passes_a_bag_without_efforts(tmp_path, plan):
    """Recorded efforts are compared with the re-plan's; a bag from before them verifies."""
    col = JOINT_NAMES.index('left_knee_pitch')

    def alter(t, i, stamp, pos, vel, effort=None):
        if t == JOINTS and i == 77:
            effort[col] += 1e-3
        return stamp

    bag, _ = record_walk(tmp_path / 'changed', plan, alter=alter)
    result = verify_bag(bag)
    assert not result.ok and result.differing_values == 1
    diff = result.first_difference
    assert (diff.topic, diff.index, diff.channel, diff.field) == (
        JOINTS, 77, 'left_knee_pitch', 'effort')
    assert diff.deviation == pytest.approx(1e-3, rel=1e-6)
    old, _ = record_walk(tmp_path / 'old', plan, efforts=False)
    assert verify_bag(old).ok


def test_verify_rejects_an_off_grid_stamp(tmp_path, plan):
    def alter(t, i, stamp, pos, vel, effort=None):
        return stamp + 1 if (t == SETPOINTS and i == 77) else stamp

    result = verify_bag(record_walk(tmp_path, plan, alter=alter)[0])
    assert not result.ok
    diff = result.first_difference
    assert (diff.topic, diff.index, diff.channel) == (SETPOINTS, 77, 'stamp')


def test_verify_fails_a_bag_of_another_walk(tmp_path, plan):
    other = plan_walk(plan.params.with_overrides({'swing.apex_height_m': 0.14}))
    bag, _ = record_walk(tmp_path, plan, custom={
        KEY_REQUEST: json.dumps(other.request)})  # JSON is YAML too
    result = verify_bag(bag)
    assert not result.ok and result.differing_values > 100
    assert result.first_difference.index < 10


def test_verify_bag_errors(tmp_path, plan):
    with pytest.raises(BagReadError, match='no such bag'):
        verify_bag(tmp_path / 'nothing')
    rec = BagRecorder(tmp_path / 'plain', custom_data={'x': 'y'})
    rec.close()
    with pytest.raises(BagReadError, match="no 'gait_planner.request'"):
        verify_bag(rec.path)
    bad = dict(plan.request)
    bad['params'] = dict(bad['params'], **{'step.length_m': -1.0})
    rec = BagRecorder(tmp_path / 'bad', custom_data={
        KEY_REQUEST: yaml.safe_dump(bad), KEY_WALK_START: '0'})
    rec.close()
    with pytest.raises(BagReadError, match='cannot re-plan.*step.length_m'):
        verify_bag(rec.path)
    rec = BagRecorder(tmp_path / 'empty', custom_data={
        KEY_REQUEST: yaml.safe_dump(plan.request), KEY_WALK_START: '0'})
    rec.add_topic(SETPOINTS, 'sensor_msgs/msg/JointState', QosSpec())
    rec.close()
    result = verify_bag(rec.path)
    assert not result.ok and 'no setpoint samples' in result.describe()


def test_verify_replans_from_the_core_parameters_and_ignores_the_node_only_ones(tmp_path, plan):
    """The stored params file holds the node-only parameters too; the request has the model's."""
    from biped_gait_planner.core.params import NODE_ONLY
    stored = plan.params.to_yaml(extra=dict(NODE_ONLY, **{'record.max_bag_bytes': 12345}))
    assert 'record.max_bag_bytes: 12345' in stored
    bag, total = record_walk(tmp_path, plan, custom={KEY_PARAMS: stored})
    result = verify_bag(bag)
    assert result.ok, result.describe()
    assert result.samples_by_topic[SETPOINTS] == total
    assert set(NODE_ONLY).isdisjoint(plan.request['params'])


def test_verify_passes_an_honest_3d_bag(tmp_path, plan3d):
    bag, total = record_walk(tmp_path, plan3d)
    with BagReader(bag) as reader:
        names = {}
        for topic, _, msg in reader.messages(topics={SETPOINTS, JOINTS}):
            names.setdefault(topic, tuple(msg.name))
    assert names[SETPOINTS] == CARTESIAN_CHANNELS + ('left_ankle_y', 'right_ankle_y', 'hip_y',
                                                     'left_foot_yaw', 'right_foot_yaw', 'hip_yaw')
    assert names[JOINTS] == JOINT_NAMES_3D
    result = verify_bag(bag)
    assert result.ok, result.describe()
    assert result.samples_by_topic == {SETPOINTS: total, JOINTS: total, TRAJECTORY: 50}
    assert result.values_compared == total * (2 * 15 + 3 * 12) + 50 * 3 * 12
    assert result.largest_by_topic[SETPOINTS] < 1e-14
    assert result.largest_by_topic[JOINTS] < 1e-12   # efforts of ~20 N m: a few ulps


@pytest.mark.parametrize('goal', [(0.5, 0.2, 0.0), (-0.3, 0.0, 0.0), (0.0, 0.0, 1.0),
                                  'velocity'])
def test_a_bag_of_a_side_walk_a_walk_back_or_a_turn_verifies_and_a_1_mm_change_does_not(
        tmp_path, goal):
    # The request holds the goal's y and yaw (a velocity walk: its strides): verify re-plans
    # the same walk, bit for bit.
    params = load_params(None, ['walk.num_steps:=2'])
    if goal == 'velocity':   # an arc of three strides, then the feet side by side
        side, goal = plan_walk(params, strides=[(0.15, 0.0, 0.3)] * 3), (0.0, 0.0, 0.8)
    else:
        side = plan_walk(params, goal_x_m=goal[0], goal_y_m=goal[1], goal_yaw_rad=goal[2])
    for name in ('honest', 'moved'):
        (tmp_path / name).mkdir()
    honest = verify_bag(record_walk(tmp_path / 'honest', side)[0])
    assert honest.ok, honest.describe()
    assert honest.largest_by_topic[SETPOINTS] < 1e-14
    channel = 'left_foot_yaw' if goal[2] else 'left_ankle_y'
    col = side.channels.index(channel)
    k = 750 if goal[2] else 300   # (a turn: at 3 s, while the feet turn; 250 Hz)
    assert not goal[2] or 0.0 < side.sample(np.array([k / 250.0])).position[0, col] < goal[2]

    def alter(t, i, stamp, pos, vel, effort=None):
        if t == SETPOINTS and i == k:
            pos[col] += 1e-3
        return stamp

    result = verify_bag(record_walk(tmp_path / 'moved', side, alter=alter)[0])
    assert not result.ok and result.differing_values == 1
    assert (result.first_difference.index, result.first_difference.channel) == (k, channel)


@pytest.mark.parametrize('topic, k, channel, which', [
    (SETPOINTS, 400, 'hip_y', 'position'),
    (SETPOINTS, 90, 'right_ankle_y', 'velocity'),
    (JOINTS, 200, 'left_hip_roll', 'velocity'),
    (JOINTS, 350, 'right_ankle_roll', 'position'),
])
def test_verify_names_the_changed_sample_of_a_3d_bag(tmp_path, plan3d, topic, k, channel,
                                                     which):
    col = (plan3d.channels if topic == SETPOINTS else plan3d.joint_names).index(channel)

    def alter(t, i, stamp, pos, vel, effort=None):
        if t == topic and i == k:
            (pos if which == 'position' else vel)[col] += 1e-6
        return stamp

    result = verify_bag(record_walk(tmp_path, plan3d, alter=alter)[0])
    assert not result.ok and result.differing_values == 1
    diff = result.first_difference
    assert (diff.topic, diff.index, diff.channel, diff.field) == (topic, k, channel, which)
    assert diff.deviation == pytest.approx(1e-6, rel=1e-6)


def test_a_3d_bag_does_not_verify_as_the_sagittal_walk_nor_back(tmp_path, plan, plan3d):
    """The request says which walk: its channels and joints are compared by name."""
    for name, recorded, claimed in (('3d', plan3d, plan), ('sagittal', plan, plan3d)):
        bag, _ = record_walk(tmp_path / name, recorded, custom={
            KEY_REQUEST: yaml.safe_dump(claimed.request, sort_keys=False)})
        result = verify_bag(bag)
        assert not result.ok
        assert result.first_difference.channel == 'name', result.describe()


def test_a_bag_recorded_before_the_3d_walk_replans_sagittal(tmp_path, plan, monkeypatch):
    """Its request has no walk.lateral: planned sagittal, whatever the default is now."""
    from biped_gait_planner.core import planner
    old = dict(plan.request)
    old['params'] = {k: v for k, v in plan.request['params'].items()
                     if k not in LATERAL_NAMES}
    seen = []
    replan = planner.plan_from_request

    def recording_replan(request):
        seen.append(request['params'].get('walk.lateral'))
        return replan(request)
    monkeypatch.setattr(planner, 'plan_from_request', recording_replan)
    bag, total = record_walk(tmp_path, plan,
                             custom={KEY_REQUEST: yaml.safe_dump(old, sort_keys=False)})
    result = verify_bag(bag)
    assert result.ok, result.describe()
    assert seen == [False]
    assert result.samples_by_topic[SETPOINTS] == total


def _verify_cli(*args):
    """Run ``biped_gait verify`` as a process, as a user does."""
    return subprocess.run([sys.executable, '-m', 'biped_gait_planner.cli.main', 'verify',
                           *map(str, args)], capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)), cwd=ROOT)


TAMPERED = (SETPOINTS, 300, 'hip_z')


@pytest.fixture(scope='module')
def bags(tmp_path_factory, plan, plan3d):
    """Return two honest bags, sagittal and 3D, and one with a position changed by 1 um."""
    root = tmp_path_factory.mktemp('bags')
    col = CARTESIAN_CHANNELS.index(TAMPERED[2])

    def alter(topic, k, stamp, pos, vel, effort=None):
        if (topic, k) == TAMPERED[:2]:
            pos[col] += 1e-6
        return stamp
    return {'good': record_walk(root / 'good', plan)[0],
            'good3d': record_walk(root / 'good3d', plan3d)[0],
            'tampered': record_walk(root / 'tampered', plan, alter=alter)[0]}


def test_verify_of_two_good_bags_prints_two_pass_lines(bags):
    res = _verify_cli(bags['good'], bags['good3d'])
    assert (res.returncode, res.stderr) == (0, ''), res
    assert res.stdout.splitlines() == [verify_bag(bags['good']).describe(),
                                       verify_bag(bags['good3d']).describe()]
    assert res.stdout.startswith(f'PASS {bags["good"]}: ')


def test_verify_fails_the_tampered_bag_and_still_verifies_the_good_one(bags):
    res = _verify_cli(bags['tampered'], bags['good'])
    assert (res.returncode, res.stderr) == (1, ''), res
    fail, passed = res.stdout.splitlines()
    assert fail == verify_bag(bags['tampered']).describe()
    assert fail.startswith(f'FAIL {bags["tampered"]}: 1 of ')
    assert f'{SETPOINTS} sample 300 ' in fail and 'hip_z position' in fail
    assert passed == verify_bag(bags['good']).describe()
    assert passed.startswith(f'PASS {bags["good"]}: ')


def test_verify_names_each_path_that_is_no_bag_and_verifies_the_rest(bags, tmp_path):
    missing, plain, empty = tmp_path / 'missing', tmp_path / 'notes.txt', tmp_path / 'empty'
    plain.write_text('not a bag\n')
    empty.mkdir()
    res = _verify_cli(missing, plain, empty, bags['good'])
    assert (res.returncode, res.stderr) == (1, ''), res
    lines = res.stdout.splitlines()
    assert lines[:2] == [f'FAIL {missing}: no such bag',
                         f'FAIL {plain}: not a bag folder (expected a folder with '
                         'metadata.yaml and a .mcap or .db3 file)']
    assert lines[2].startswith(f'FAIL {empty}: metadata.yaml is missing')
    assert lines[2].endswith(f'"biped_gait recover {empty}"')
    assert lines[3].startswith(f'PASS {bags["good"]}: ') and len(lines) == 4
    # A bag of something that is no walk: its custom data lack the plan.
    rec = BagRecorder(tmp_path / 'plain', custom_data={'x': 'y'})
    rec.close()
    res = _verify_cli(rec.path)
    assert res.returncode == 1 and res.stdout.startswith(
        f"FAIL {rec.path}: custom_data has no 'gait_planner.request'"), res


def test_verify_json_summary_per_bag_and_totals(bags, tmp_path):
    out, missing = tmp_path / 'summary.json', tmp_path / 'missing'
    res = _verify_cli(bags['good'], bags['tampered'], missing, '--json', out)
    assert res.returncode == 1, res
    summary = json.loads(out.read_text())
    assert len(res.stdout.splitlines()) == 3
    assert [b['line'] for b in summary['bags']] == res.stdout.splitlines()
    good, tampered = verify_bag(bags['good']), verify_bag(bags['tampered'])
    assert summary['passed'] is False
    assert summary['totals'] == {
        'bags': 3, 'passed': 1, 'failed': 2, 'errors': 1,
        'samples': good.samples_compared + tampered.samples_compared,
        'values': good.values_compared + tampered.values_compared, 'differing_values': 1,
        'largest_deviation': tampered.largest_deviation}
    first, second, third = summary['bags']
    assert set(first) == set(second) == set(third) == {
        'bag', 'path', 'passed', 'line', 'error', 'reason', 'samples', 'values',
        'differing_values', 'largest_deviation', 'largest', 'first_difference',
        'samples_by_topic', 'largest_by_topic'}
    assert first['bag'] == first['path'] == str(bags['good'])
    assert (first['passed'], first['error'], first['reason']) == (True, None, None)
    assert first['samples'] == good.samples_compared and first['values'] == good.values_compared
    assert first['largest_deviation'] == good.largest_deviation
    assert first['largest']['topic'] == good.largest.topic == TRAJECTORY
    assert first['first_difference'] is None
    assert first['samples_by_topic'] == good.samples_by_topic
    assert second['passed'] is False and second['differing_values'] == 1
    diff = second['first_difference']
    assert (diff['topic'], diff['index'], diff['channel'], diff['field']) == \
        TAMPERED + ('position',)
    assert diff['deviation'] == pytest.approx(1e-6, rel=1e-6)
    assert diff['recorded'] - diff['expected'] == pytest.approx(1e-6, rel=1e-6)
    assert third == {'bag': str(missing), 'path': str(missing), 'passed': False,
                     'line': f'FAIL {missing}: no such bag', 'error': 'no such bag',
                     'reason': None, 'samples': 0, 'values': 0, 'differing_values': 0,
                     'largest_deviation': None, 'largest': None, 'first_difference': None,
                     'samples_by_topic': {}, 'largest_by_topic': {}}
    # --json - prints the same summary alone on stdout (strict JSON: no NaN or Infinity)
    res = _verify_cli(bags['good'], bags['tampered'], missing, '--json', '-')
    assert res.returncode == 1 and res.stderr == ''
    assert json.loads(res.stdout, parse_constant=pytest.fail) == summary


def test_verify_json_of_a_structural_difference_is_strict_json(tmp_path, plan, plan3d):
    """A name that differs has an infinite deviation: null in the summary, not Infinity."""
    bag, _ = record_walk(tmp_path, plan3d, custom={
        KEY_REQUEST: yaml.safe_dump(plan.request, sort_keys=False)})
    res = _verify_cli(bag, '--json', '-')
    assert res.returncode == 1, res
    (entry,) = json.loads(res.stdout, parse_constant=pytest.fail)['bags']
    assert entry['first_difference']['channel'] == 'name'
    assert entry['first_difference']['deviation'] is None
    assert entry['first_difference']['expected'] == list(plan.channels)


def test_verify_bags_returns_frozen_verdicts_in_order(bags, tmp_path):
    seen = []
    paths = [bags['tampered'], tmp_path / 'missing', bags['good']]
    report = verify_bags(paths, progress=seen.append)
    assert isinstance(report, VerifyReport) and not report.ok
    assert list(report.verdicts) == seen and all(isinstance(v, BagVerdict) for v in seen)
    assert [v.ok for v in seen] == [False, False, True]
    assert [v.bag for v in seen] == [str(p) for p in paths]
    assert seen[0].result.first_difference.index == 300 and seen[1].result is None
    with pytest.raises(dataclasses.FrozenInstanceError):
        seen[2].error = 'changed'
    assert verify_bags([bags['good'], bags['good3d']]).ok and not verify_bags([]).ok


def test_verify_usage_errors_exit_2():
    res = _verify_cli()
    assert res.returncode == 2 and res.stdout == ''
    (line,) = res.stderr.splitlines()
    assert 'verify' in line and 'BAG' in line
    res = _verify_cli('x', '--json', '/no/such/folder/summary.json')
    assert res.returncode == 2 and res.stdout == ''
    assert "--json = '/no/such/folder/summary.json': cannot be written" in res.stderr


def test_a_3d_bag_recorded_before_the_headings_verifies_on_its_twelve_channels(
        tmp_path, plan3d):
    # A bag of the second release: the setpoints without the three ..._yaw channels.
    width = len(plan3d.channels) - 3

    def old_release(t, i, stamp, pos, vel, effort=None):
        if t == SETPOINTS:
            del pos[width:], vel[width:]
        return stamp

    bag, total = record_walk(tmp_path, plan3d, alter=old_release, extra_s=0.0,
                             channels=plan3d.channels[:width])
    result = verify_bag(bag)
    assert result.ok, result.describe()
    assert result.samples_by_topic[SETPOINTS] == total
