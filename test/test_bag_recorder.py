"""
Tests of BagRecorder: bag layout, QoS and custom data, read back by rosbags and by mcap.

Every bag is read twice, by rosbags' AnyReader and by the independent ``mcap`` +
``mcap-ros2-support`` readers, and the counts, types, values, QoS and custom data compared with
what was written.
"""

import json
import re
import tempfile
import threading
import time

from bag_helpers import stored_ros_distros
import biped_gait_planner
from biped_gait_planner.bag.convert import JointStateTemplate
from biped_gait_planner.bag.errors import BagError, RecordError
from biped_gait_planner.bag.keys import KEY_RECORDER, KEY_SUMMARY, KEY_VERSION, LEGACY_KEYS
from biped_gait_planner.bag.qos import QosSpec
from biped_gait_planner.bag.reader import BagReader
from biped_gait_planner.bag.recorder import BagRecorder
from hypothesis import given, settings, strategies as st
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.interfaces import QosDurability, QosReliability
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores
import yaml

STORE = get_typestore(Stores.ROS2_JAZZY)
SETPOINTS = '/gait_planner/setpoints'
HIP_PATH = '/gait_planner/hip_path'
TRAJECTORY = '/gait_planner/trajectory'
DIAGNOSTICS = '/diagnostics'
LATCHED = QosSpec('reliable', 'transient_local', 1)


def rclpy_joint_state(k, names=('a', 'b', 'c')):
    """Return an rclpy JointState with position k + i and velocity -k."""
    from sensor_msgs.msg import JointState
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 100 + k // 1000, (k % 1000) * 10**6
    msg.header.frame_id = 'odom'
    msg.name = list(names)
    msg.position = [k + i * 0.5 for i in range(len(names))]
    msg.velocity = [-float(k)] * len(names)
    return msg


def rclpy_path(n):
    """Return an rclpy nav_msgs/Path with n poses along x."""
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path as PathMsg
    msg = PathMsg()
    msg.header.frame_id = 'odom'
    for i in range(n):
        pose = PoseStamped()
        pose.header.frame_id = 'odom'
        pose.pose.position.x = 0.1 * i
        pose.pose.orientation.y = np.sin(0.05)
        pose.pose.orientation.w = np.cos(0.05)
        msg.poses.append(pose)
    return msg


def rclpy_trajectory():
    """Return an rclpy JointTrajectory with two points."""
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    msg = JointTrajectory()
    msg.joint_names = ['j1', 'j2']
    for i in range(2):
        point = JointTrajectoryPoint()
        point.positions = [0.1 * i, 0.2 * i]
        point.velocities = [1.0, 2.0]
        point.accelerations = [3.0, 4.0]
        point.time_from_start.sec = i
        point.time_from_start.nanosec = 5
        msg.points.append(point)
    return msg


def rclpy_diagnostics():
    """Return an rclpy DiagnosticArray with one WARN status (its level is a bytes field)."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    status = DiagnosticStatus(level=DiagnosticStatus.WARN, name='gait_planner: stream',
                              message='late samples', hardware_id='gait_planner')
    status.values = [KeyValue(key='late', value='3')]
    msg = DiagnosticArray()
    msg.status = [status]
    return msg


def rosbags_joint_state(k):
    """Return a rosbags JointState (the recorder takes these unchanged)."""
    js = STORE.types['sensor_msgs/msg/JointState']
    header = STORE.types['std_msgs/msg/Header']
    stamp = STORE.types['builtin_interfaces/msg/Time']
    return js(header(stamp(200, k), 'odom'), ['a', 'b', 'c'],
              np.array([k, k + 0.5, k + 1.0]), np.array([-1.0 * k] * 3), np.zeros(0))


def record_mixed(directory, storage, n=300):
    """Record n rclpy and n rosbags JointStates, a path, a trajectory and diagnostics."""
    rec = BagRecorder(directory, storage=storage,
                      custom_data={'params': 'step:\n  length_m: 0.25\n', 'rate_hz': '1000.0',
                                   'plan_request': {'goal_x_m': 1.0}})
    rec.add_topic(SETPOINTS, 'sensor_msgs/msg/JointState', QosSpec('reliable', 'volatile', 50))
    rec.add_topic(HIP_PATH, 'nav_msgs/Path', LATCHED)
    rec.add_topic(TRAJECTORY, 'trajectory_msgs/msg/JointTrajectory', LATCHED)
    rec.add_topic(DIAGNOSTICS, 'diagnostic_msgs/msg/DiagnosticArray',
                  QosSpec('best_effort', 'volatile', 5))
    rec.write(HIP_PATH, 10, rclpy_path(7))
    rec.write(TRAJECTORY, 11, rclpy_trajectory())
    for k in range(n):
        assert rec.write(SETPOINTS, 1000 + 2 * k, rclpy_joint_state(k))
        assert rec.write(SETPOINTS, 1001 + 2 * k, rosbags_joint_state(k))
    rec.write(DIAGNOSTICS, 5000, rclpy_diagnostics())
    info = rec.close(summary={'duration_s': 4.5, 'num_steps': 4})
    return rec, info


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_round_trip_with_rosbags(tmp_path, storage):
    n = 300
    rec, info = record_mixed(tmp_path, storage, n)
    assert info.dropped == 0 and info.error is None
    assert info.message_counts == {SETPOINTS: 2 * n, HIP_PATH: 1, TRAJECTORY: 1, DIAGNOSTICS: 1}
    assert info.path == str(rec.path) and rec.path.parent == tmp_path.resolve()
    assert (rec.path / 'metadata.yaml').is_file()
    suffix = '.mcap' if storage == 'mcap' else '.db3'
    assert [p.suffix for p in rec.path.iterdir() if p.name != 'metadata.yaml'] == [suffix]

    with AnyReader([rec.path], default_typestore=STORE) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert {t: c.msgcount for t, c in conns.items()} == info.message_counts
        assert conns[SETPOINTS].msgtype == 'sensor_msgs/msg/JointState'
        assert conns[HIP_PATH].msgtype == 'nav_msgs/msg/Path'
        qos = conns[HIP_PATH].ext.offered_qos_profiles[0]
        assert qos.durability == QosDurability.TRANSIENT_LOCAL and qos.depth == 1
        qos = conns[DIAGNOSTICS].ext.offered_qos_profiles[0]
        assert qos.reliability == QosReliability.BEST_EFFORT and qos.depth == 5
        assert conns[SETPOINTS].ext.offered_qos_profiles[0].depth == 50
        positions = []
        for conn, stamp, raw in reader.messages(connections=[conns[SETPOINTS]]):
            msg = reader.deserialize(raw, conn.msgtype)
            positions.append(msg.position[0])
            k = (stamp - 1000) // 2
            assert msg.position[0] == k and msg.velocity[2] == -k
            assert msg.name == ['a', 'b', 'c'] and msg.header.frame_id == 'odom'
        assert positions == [k for k in range(n) for _ in range(2)]
        path = next(reader.deserialize(raw, c.msgtype)
                    for c, _, raw in reader.messages(connections=[conns[HIP_PATH]]))
        assert len(path.poses) == 7 and path.poses[3].pose.position.x == pytest.approx(0.3)
        diag = next(reader.deserialize(raw, c.msgtype)
                    for c, _, raw in reader.messages(connections=[conns[DIAGNOSTICS]]))
        assert diag.status[0].level == 1 and diag.status[0].values[0].value == '3'
        traj = next(reader.deserialize(raw, c.msgtype)
                    for c, _, raw in reader.messages(connections=[conns[TRAJECTORY]]))
        assert list(traj.points[1].accelerations) == [3.0, 4.0]
        assert traj.points[1].time_from_start.sec == 1

    with BagReader(rec.path) as bag:
        custom = bag.custom_data
        assert bag.storage == storage
        assert bag.topics[HIP_PATH].qos == LATCHED
    # One version and one summary (JSON); none under the old recorder's keys.
    assert custom[KEY_VERSION] == biped_gait_planner.__version__
    assert json.loads(custom[KEY_SUMMARY]) == {'duration_s': 4.5, 'num_steps': 4}
    assert not set(LEGACY_KEYS.values()) & set(custom)
    assert yaml.safe_load(custom['params']) == {'step': {'length_m': 0.25}}
    assert yaml.safe_load(custom['plan_request']) == {'goal_x_m': 1.0}
    assert yaml.safe_load(custom[KEY_RECORDER])['dropped'] == 0


def test_mcap_readers_agree(tmp_path):
    n = 200
    rec, info = record_mixed(tmp_path, 'mcap', n)
    (mcap_file,) = rec.path.glob('*.mcap')
    with mcap_file.open('rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        channels = {c.id: c for c in summary.channels.values()}
        counts = {channels[cid].topic: count
                  for cid, count in summary.statistics.channel_message_counts.items()}
        assert counts == info.message_counts
        types = {c.topic: summary.schemas[c.schema_id].name for c in channels.values()}
        assert types[TRAJECTORY] == 'trajectory_msgs/msg/JointTrajectory'
        qos = {c.topic: yaml.safe_load(c.metadata['offered_qos_profiles'])[0]
               for c in channels.values()}
        assert qos[HIP_PATH]['durability'] == 'transient_local'
        assert qos[DIAGNOSTICS]['reliability'] == 'best_effort'
        decoded = [(ch.topic, msg.log_time, dec)
                   for _, ch, msg, dec in reader.iter_decoded_messages()]
        assert len(decoded) == info.message_count
        joint = [(t, d) for topic, t, d in decoded if topic == SETPOINTS]
        assert [d.position[0] for _, d in joint] == [k for k in range(n) for _ in range(2)]
        assert all(t == 1000 + i for i, (t, _) in enumerate(joint))
        diag = next(d for topic, _, d in decoded if topic == DIAGNOSTICS)
        assert diag.status[0].message == 'late samples'
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    custom = yaml.safe_load(meta['rosbag2']['serialized_metadata'])['custom_data']
    assert custom[KEY_VERSION] == biped_gait_planner.__version__
    assert json.loads(custom[KEY_SUMMARY])['num_steps'] == 4


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_ros_distro_is_jazzy_everywhere(tmp_path, storage):
    rec, info = record_mixed(tmp_path, storage, 20)
    distros = stored_ros_distros(rec.path)
    assert len(distros) == (2 if storage == 'mcap' else 3)
    assert set(distros.values()) == {'jazzy'}, distros
    assert sorted(p.name for p in rec.path.iterdir()) == sorted(
        ['metadata.yaml', rec.path.name + ('.mcap' if storage == 'mcap' else '.db3')])
    with Reader(rec.path) as reader:  # the rewritten metadata.yaml: every field kept
        assert reader.ros_distro == 'jazzy'
        assert reader.message_count == info.message_count
    with BagReader(rec.path) as bag:
        assert json.loads(bag.custom_data[KEY_SUMMARY])['num_steps'] == 4
    with AnyReader([rec.path], default_typestore=STORE) as reader:
        assert sum(1 for _ in reader.messages()) == info.message_count


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_stored_parameters_hold_every_parameter_node_only_ones_included(tmp_path, storage):
    """The node stores ``params.to_yaml(extra=<node-only values>)``: a ROS params file."""
    from biped_gait_planner.core.params import (GaitParams, load_params, NODE_ONLY,
                                                PARAMETER_SPECS, read_params_file)
    params = GaitParams().with_overrides({'record.tail_s': 0.25, 'walk.num_steps': 3})
    node_only = dict(NODE_ONLY, **{'walk.max_request_steps': 42})
    rec = BagRecorder(tmp_path, storage=storage, custom_data={
        'gait_planner.params': params.to_yaml(extra=node_only)})
    rec.add_topic(SETPOINTS, 'sensor_msgs/msg/JointState')
    rec.write(SETPOINTS, 1000, rclpy_joint_state(0))
    rec.close()
    with Reader(rec.path) as reader:
        text = reader.storage.metadata.custom['gait_planner.params']
    stored = yaml.safe_load(text)['gait_planner']['ros__parameters']
    assert set(stored) == {spec.name for spec in PARAMETER_SPECS} | set(NODE_ONLY)
    assert stored['record.tail_s'] == 0.25 and stored['walk.num_steps'] == 3
    assert stored['record.max_bag_bytes'] == 2 ** 30 == 1073741824  # the default: 1 GiB
    assert stored['walk.max_request_steps'] == 42 and stored['stream.realtime_priority'] == 0
    copy = tmp_path / 'params.yaml'
    copy.write_text(text)
    assert read_params_file(copy) == stored  # usable as the node's --params-file
    assert load_params(copy) == params       # and as biped_gait's --params (node-only ignored)


def test_new_folder_every_time_never_overwrites(tmp_path):
    taken = []
    for _ in range(3):
        rec = BagRecorder(tmp_path)
        taken.append(rec.path)
        rec.close()
    assert len(set(taken)) == 3
    assert all(p.parent == tmp_path.resolve() and p.name.startswith('walk_') for p in taken)
    # A folder that already has the next name is skipped, not reused.
    stamp = time.strftime('%Y%m%dT%H%M%S')
    blocker = tmp_path / f'walk_{stamp}'
    blocker.mkdir(exist_ok=True)
    (blocker / 'keep.txt').write_text('mine')
    rec = BagRecorder(tmp_path)
    rec.close()
    assert rec.path != blocker and (blocker / 'keep.txt').read_text() == 'mine'


def test_folder_names_carry_the_walk_number(tmp_path):
    walks = (3, 4, 12, 3, 3)
    names = []
    for walk in walks:
        rec = BagRecorder(tmp_path, prefix='gait_planner', walk=walk)
        rec.close()
        names.append(rec.path.name)
    groups = {}
    for name, walk in zip(names, walks):
        match = re.fullmatch(r'(gait_planner_\d{8}T\d{6}_walk(\d{4}))(?:_(\d{4}))?', name)
        assert match and int(match.group(2)) == walk, name
        groups.setdefault(match.group(1), []).append(int(match.group(3) or 1))
    assert len(set(names)) == len(walks)
    # A name taken (the same walk in the same second) gets the next serial: 0002, 0003, ...
    assert all(serials == list(range(1, len(serials) + 1)) for serials in groups.values())
    with pytest.raises(RecordError, match='walk = -1: must be an integer >= 0'):
        BagRecorder(tmp_path, walk=-1)


def test_bad_directory_and_arguments_raise_record_error(tmp_path):
    afile = tmp_path / 'a_file'
    afile.write_text('x')
    for directory in (afile, afile / 'sub'):
        with pytest.raises(RecordError) as err:
            BagRecorder(directory)
        assert str(directory) in str(err.value)
    with pytest.raises(RecordError, match="storage = 'rosbag1'"):
        BagRecorder(tmp_path, storage='rosbag1')
    with pytest.raises(RecordError, match='prefix'):
        BagRecorder(tmp_path, prefix='../escape')
    assert not (tmp_path.parent / 'escape').exists()
    assert isinstance(RecordError('d', 'r'), BagError)


def test_topic_errors(tmp_path):
    rec = BagRecorder(tmp_path)
    try:
        with pytest.raises(RecordError, match='not a ROS 2 Jazzy type'):
            rec.add_topic('/x', 'no_pkg/msg/Nothing', QosSpec())
        with pytest.raises(RecordError, match='absolute'):
            rec.add_topic('x', 'std_msgs/msg/String', QosSpec())
        rec.add_topic('/x', 'std_msgs/msg/String', QosSpec())
        with pytest.raises(RecordError, match='added twice'):
            rec.add_topic('/x', 'std_msgs/msg/String', QosSpec())
        with pytest.raises(RecordError, match="'/y' was not added"):
            rec.write('/y', 1, object())
        with pytest.raises(ValueError, match='durability'):
            QosSpec('reliable', 'persistent', 1)
    finally:
        rec.close()


def test_full_queue_drops_and_counts(tmp_path):
    rec = BagRecorder(tmp_path, max_queue=5)
    rec.add_topic(SETPOINTS, 'sensor_msgs/msg/JointState', QosSpec())
    msgs = [rosbags_joint_state(k) for k in range(2000)]
    accepted = sum(rec.write(SETPOINTS, k, m) for k, m in enumerate(msgs))
    info = rec.close()
    assert info.dropped > 0
    assert accepted + info.dropped == 2000
    assert info.message_counts[SETPOINTS] == accepted
    with BagReader(rec.path) as bag:
        assert bag.topics[SETPOINTS].message_count == accepted


def test_close_is_idempotent_and_thread_safe(tmp_path):
    rec = BagRecorder(tmp_path)
    rec.add_topic(SETPOINTS, 'sensor_msgs/msg/JointState', QosSpec())
    for k in range(500):
        rec.write(SETPOINTS, k, rclpy_joint_state(k))
    results = []
    threads = [threading.Thread(target=lambda: results.append(rec.close())) for _ in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert len(results) == 4 and all(r is results[0] for r in results)
    assert results[0].message_counts[SETPOINTS] == 500
    assert rec.close() is results[0]
    assert rec.write(SETPOINTS, 1, rclpy_joint_state(1)) is False
    assert rec.dropped == 1


def test_bad_message_stops_recording_with_error(tmp_path):
    errors = []
    rec = BagRecorder(tmp_path, on_error=errors.append)
    rec.add_topic(SETPOINTS, 'sensor_msgs/msg/JointState', QosSpec())
    for k in range(10):
        rec.write(SETPOINTS, k, rclpy_joint_state(k))
    rec.write(SETPOINTS, 10, object())  # not a JointState
    deadline = time.monotonic() + 5
    while rec.error is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert rec.write(SETPOINTS, 11, rclpy_joint_state(11)) is False
    info = rec.close()
    assert len(errors) == 1 and errors[0] is rec.error
    assert 'cannot convert a object to sensor_msgs/msg/JointState' in info.error
    assert info.message_counts[SETPOINTS] == 10 and info.dropped == 2
    with BagReader(rec.path) as bag:
        assert bag.topics[SETPOINTS].message_count == 10


def test_disk_full_stops_recording_keeps_what_was_written(tmp_path):
    errors = []
    rec = BagRecorder(tmp_path, on_error=errors.append, flush_interval_s=0.05)
    rec.add_topic(SETPOINTS, 'sensor_msgs/msg/JointState', QosSpec())
    for k in range(20):
        rec.write(SETPOINTS, k, rclpy_joint_state(k))
    while rec.queued:
        time.sleep(0.01)
    storage = rec._writer.storage

    def full(*args):
        raise OSError(28, 'No space left on device')
    storage.write = full
    for k in range(20, 30):
        rec.write(SETPOINTS, k, rclpy_joint_state(k))
    info = rec.close()
    assert 'No space left on device' in info.error and len(errors) == 1
    assert info.message_counts[SETPOINTS] == 20 and info.dropped == 10
    with AnyReader([rec.path], default_typestore=STORE) as reader:
        assert reader.message_count == 20


def test_size_limit(tmp_path):
    rec = BagRecorder(tmp_path, max_bag_bytes=20000)
    rec.add_topic(SETPOINTS, 'sensor_msgs/msg/JointState', QosSpec())
    for k in range(1000):
        rec.write(SETPOINTS, k, rclpy_joint_state(k))
    info = rec.close()
    assert 'size limit' in info.error
    assert 0 < info.bytes_written <= 20000
    assert info.message_counts[SETPOINTS] + info.dropped == 1000
    with BagReader(rec.path) as bag:
        assert bag.message_count == info.message_counts[SETPOINTS]


def test_a_burst_of_4000_messages_is_written_whole(tmp_path):
    """
    Two seconds of a 2 kHz stream queued at once are all written and read back.

    The speed is the bench's (``bench/bench_bag.py``: record_*_throughput_msgs_per_s).
    """
    names = [f'ch{i}' for i in range(9)]
    msgs = [rclpy_joint_state(k, names) for k in range(4000)]
    rec = BagRecorder(tmp_path, max_queue=10000)
    rec.add_topic(SETPOINTS, 'sensor_msgs/msg/JointState', QosSpec())
    for k, msg in enumerate(msgs):
        rec.write(SETPOINTS, k, msg)
    info = rec.close()
    assert info.dropped == 0 and info.message_counts[SETPOINTS] == 4000
    with BagReader(rec.path) as bag:
        assert bag.message_count == 4000


def _joint_state_values(n):
    floats = st.lists(st.floats(allow_nan=False), min_size=n, max_size=n)
    return st.tuples(st.integers(-2**31, 2**31 - 1), st.integers(0, 10**9 - 1),
                     st.text(max_size=9), st.lists(st.text(max_size=7), min_size=n, max_size=n),
                     floats, floats, st.booleans())


@settings(max_examples=40, deadline=None)
@given(states=st.lists(st.integers(0, 7).flatmap(_joint_state_values), min_size=1, max_size=8))
def test_recorded_joint_state_objects_equal_the_template_bytes(states):
    """A JointState object goes through the typestore into the bytes JointStateTemplate packs."""
    js = STORE.types['sensor_msgs/msg/JointState']
    header = STORE.types['std_msgs/msg/Header']
    stamp = STORE.types['builtin_interfaces/msg/Time']
    with tempfile.TemporaryDirectory() as directory:
        rec = BagRecorder(directory)
        rec.add_topic('/js', 'sensor_msgs/msg/JointState', QosSpec())
        for k, (sec, nsec, frame, names, position, velocity, as_rclpy) in enumerate(states):
            if as_rclpy:
                from sensor_msgs.msg import JointState
                msg = JointState()
                msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nsec
                msg.header.frame_id = frame
                msg.name, msg.position, msg.velocity = names, position, velocity
            else:
                msg = js(header(stamp(sec, nsec), frame), names, np.array(position, dtype=float),
                         np.array(velocity, dtype=float), np.zeros(0))
            assert rec.write('/js', k, msg)
        info = rec.close()
        assert info.message_counts == {'/js': len(states)} and info.error is None
        with Reader(info.path) as reader:
            stored = [bytes(raw) for _, _, raw in reader.messages()]
    assert len(stored) == len(states)
    for data, (sec, nsec, frame, names, position, velocity, _) in zip(stored, states):
        template = JointStateTemplate(frame, names)
        assert data == template.pack(sec * 10**9 + nsec, position, velocity)
        # And what the typestore reads back is the message.
        back = STORE.deserialize_cdr(data, 'sensor_msgs/msg/JointState')
        assert back.name == names and back.header.frame_id == frame
        assert list(back.position) == position and back.header.stamp.nanosec == nsec


@pytest.mark.parametrize('frame', ['', 'o', 'odom', 'world_2', 'a_long_frame_name'])
@pytest.mark.parametrize('names', [[], ['hip_x'], ['l_hip', 'l_knee', 'l_ankle', 'r_hip',
                                                   'r_knee', 'r_ankle'],
                                   [f'j{"x" * k}' for k in range(9)]])
@pytest.mark.parametrize('effort', [False, True])
def test_joint_state_template_bytes_equal_the_typestore(frame, names, effort):
    rng = np.random.default_rng(len(frame) * 10 + len(names))
    template = JointStateTemplate(frame, names, effort=effort)
    for _ in range(3):
        stamp = int(rng.integers(0, 2 ** 40))
        position = rng.uniform(-2, 2, len(names)).tolist()
        velocity = rng.uniform(-2, 2, len(names)).tolist()
        efforts = rng.uniform(-50, 50, len(names) if effort else 0).tolist()
        reference = STORE.types['sensor_msgs/msg/JointState'](
            STORE.types['std_msgs/msg/Header'](
                STORE.types['builtin_interfaces/msg/Time'](stamp // 10 ** 9, stamp % 10 ** 9),
                frame), names, np.array(position), np.array(velocity), np.array(efforts))
        data = template.pack(stamp, position, velocity, efforts)
        assert data == bytes(STORE.serialize_cdr(reference, 'sensor_msgs/msg/JointState'))
        assert len(data) == template.size


def test_recorder_writes_cdr_bytes_as_given(tmp_path):
    template = JointStateTemplate('odom', ['a', 'b'])
    rec = BagRecorder(tmp_path)
    rec.add_topic('/js', 'sensor_msgs/msg/JointState', QosSpec())
    for k in range(50):
        assert rec.write('/js', k * 1_000_000, template.pack(k * 1_000_000, [k, 1.0], [0.5, k]))
    info = rec.close()
    assert info.message_counts == {'/js': 50} and info.dropped == 0
    with Reader(info.path) as reader:
        got = [STORE.deserialize_cdr(raw, 'sensor_msgs/msg/JointState')
               for _, _, raw in reader.messages()]
    assert [list(m.position) for m in got] == [[float(k), 1.0] for k in range(50)]
    assert got[7].header.stamp.nanosec == 7_000_000 and got[7].name == ['a', 'b']
