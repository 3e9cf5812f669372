"""
Recovery: a bag whose recorder was SIGKILLed is salvaged into a readable bag.

The recorder closes an MCAP chunk (or commits sqlite3) every 0.25 s, so every message older than
one second before the kill must be in the recovered bag, in order and without gaps.
"""

import json
from pathlib import Path
import shutil
import signal
import time

from bag_helpers import start_helper, stored_ros_distros
import biped_gait_planner
from biped_gait_planner.bag.errors import BagError, BagReadError, RecordError
from biped_gait_planner.bag.keys import (KEY_RECOVERED_FROM, KEY_RECOVERED_MESSAGES, KEY_SUMMARY,
                                         KEY_VERSION)
from biped_gait_planner.bag.qos import QosSpec
from biped_gait_planner.bag.reader import BagReader
from biped_gait_planner.bag.recorder import BagRecorder
from biped_gait_planner.bag.recover import recover_bag
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores

STORE = get_typestore(Stores.ROS2_JAZZY)


def read_sequences(bag):
    """Return {topic: [(k, header stamp ns)]} read with rosbags."""
    seqs = {}
    with AnyReader([Path(bag)], default_typestore=STORE) as reader:
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.msgtype != 'sensor_msgs/msg/JointState':
                continue
            stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            seqs.setdefault(conn.topic, []).append((int(msg.position[0]), stamp))
    return seqs


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_sigkill_then_recover(tmp_path, ros_env, storage):
    proc, bag = start_helper(tmp_path, ros_env, '--storage', storage)
    time.sleep(2.0)
    kill_ns = time.time_ns()
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=30)
    assert not (bag / 'metadata.yaml').exists()
    with pytest.raises(BagReadError, match='not closed'):
        BagReader(bag)

    result = recover_bag(bag)
    print(result.describe())
    assert not result.complete
    out = tmp_path / result.path.rsplit('/', 1)[1]
    assert out.name == bag.name + '_recovered' and (out / 'metadata.yaml').is_file()
    assert set(stored_ros_distros(out).values()) == {'jazzy'}
    seqs = read_sequences(out)
    assert {t: len(s) for t, s in seqs.items()} == result.message_counts
    assert set(seqs) == {'/gait_planner/setpoints', '/gait_planner/joint_setpoints'}
    for topic, seq in seqs.items():
        ks = [k for k, _ in seq]
        assert ks == list(range(len(ks))), f'{topic}: gap or disorder'
        # Every message written more than 1 s before the kill is there.
        assert seq[-1][1] >= kill_ns - 10**9, f'{topic}: lost messages older than 1 s'
        assert len(ks) > 500
    custom = result.custom_data
    assert custom['helper'] == 'bag_record_helper' and custom['rate_hz'] == '1000.0'
    assert custom[KEY_RECOVERED_MESSAGES] == str(result.recovered)
    assert custom[KEY_VERSION] == biped_gait_planner.__version__  # written at the start
    with BagReader(out) as reader:
        assert reader.custom_data[KEY_RECOVERED_FROM] == str(bag)
        assert reader.topics['/gait_planner/setpoints'].qos == QosSpec('reliable', 'volatile', 10)
    if storage == 'mcap':
        (mcap_file,) = out.glob('*.mcap')
        with mcap_file.open('rb') as stream:
            decoded = list(make_reader(stream, decoder_factories=[DecoderFactory()])
                           .iter_decoded_messages())
        assert len(decoded) == result.recovered
    with pytest.raises(RecordError, match='exists already'):
        recover_bag(bag, out)


def make_chunked_bag(directory, bursts=8, per_burst=40):
    """Record a closed mcap bag with one chunk per burst; return (bag, [k in order])."""
    rec = BagRecorder(directory, flush_interval_s=0.01, custom_data={'note': 'chunked'})
    rec.add_topic('/a', 'sensor_msgs/msg/JointState', QosSpec())
    rec.add_topic('/b', 'std_msgs/msg/String', QosSpec('best_effort', 'transient_local', 3))
    js = STORE.types['sensor_msgs/msg/JointState']
    header = STORE.types['std_msgs/msg/Header']
    stamp = STORE.types['builtin_interfaces/msg/Time']
    text = STORE.types['std_msgs/msg/String']
    k = 0
    for _ in range(bursts):
        for _ in range(per_burst):
            msg = js(header(stamp(1, k), 'f'), ['x'], np.array([float(k)]), np.zeros(1),
                     np.zeros(0))
            rec.write('/a', 1000 + k, msg)
            rec.write('/b', 1000 + k, text(f'message {k}'))
            k += 1
        deadline = time.monotonic() + 2
        while rec.queued and time.monotonic() < deadline:
            time.sleep(0.005)
        time.sleep(0.04)
    info = rec.close()
    assert info.message_count == 2 * k
    return rec.path, k


def test_recover_any_truncation_gives_a_prefix(tmp_path):
    bag, total = make_chunked_bag(tmp_path / 'src')
    (mcap_file,) = bag.glob('*.mcap')
    data = mcap_file.read_bytes()
    previous = -1
    cuts = sorted({int(x) for x in np.linspace(20, len(data), 40)} | {len(data) - 1, len(data)})
    for i, cut in enumerate(cuts):
        damaged = tmp_path / f'cut{i}' / 'bag'
        damaged.mkdir(parents=True)
        (damaged / 'bag.mcap').write_bytes(data[:cut])
        result = recover_bag(damaged)
        seqs = read_sequences(result.path) if result.recovered else {}
        ks = [k for k, _ in seqs.get('/a', [])]
        assert ks == list(range(len(ks)))
        assert result.recovered >= previous
        previous = result.recovered
        # Complete = the data section ended (DataEnd) before the cut: nothing was lost.
        assert result.complete or cut < len(data)
        if result.complete:
            assert result.message_counts == {'/a': total, '/b': total}
            assert result.lost_bytes == 0
        if result.recovered:
            with BagReader(result.path) as reader:
                assert reader.custom_data['note'] == 'chunked'
                assert set(reader.topics) == {'/a', '/b'}
                assert reader.topics['/b'].qos == QosSpec('best_effort', 'transient_local', 3)
                assert reader.message_count == result.recovered
    # The last chunks are closed at the 0.01 s flushes: a cut anywhere loses at most the end.
    assert previous == 2 * total


def test_recover_closed_sqlite_bag_and_bad_input(tmp_path):
    rec = BagRecorder(tmp_path / 'src', storage='sqlite3',
                      custom_data={'k': 'v', KEY_SUMMARY: '{"ended": null}'})
    rec.add_topic('/s', 'std_msgs/msg/String', QosSpec())
    text = STORE.types['std_msgs/msg/String']
    for i in range(50):
        rec.write('/s', i, text(str(i)))
    rec.close(summary={'ended': 'done'})
    result = recover_bag(rec.path, tmp_path / 'out')
    assert result.complete and result.message_counts == {'/s': 50}
    assert result.storage == 'sqlite3' and result.custom_data['k'] == 'v'
    # The closing metadata's summary replaces the one given at the start.
    assert json.loads(result.custom_data[KEY_SUMMARY]) == {'ended': 'done'}
    with BagReader(tmp_path / 'out') as reader:
        assert [m.data for _, _, m in reader.messages()] == [str(i) for i in range(50)]
    assert set(stored_ros_distros(tmp_path / 'out').values()) == {'jazzy'}

    with pytest.raises(BagReadError, match='no such bag'):
        recover_bag(tmp_path / 'missing')
    empty = tmp_path / 'empty'
    empty.mkdir()
    with pytest.raises(BagReadError, match='no .mcap or .db3'):
        recover_bag(empty)
    junk = tmp_path / 'junk'
    junk.mkdir()
    (junk / 'junk.mcap').write_bytes(b'not an mcap file at all')
    with pytest.raises(BagError, match='bad magic'):
        recover_bag(junk)
    shutil.rmtree(junk)
