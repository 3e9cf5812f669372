"""
Signals: a recorder process stopped by SIGINT or SIGTERM leaves a closed, complete bag.

The helper process (``support/bag_record_helper.py``) records two JointState topics at 1 kHz
each and closes its recorder from its signal path; the bag must hold exactly the messages that
``write`` accepted, readable by rosbags and by the mcap readers.
"""

import json
import signal
import time

from bag_helpers import start_helper
from mcap.reader import make_reader
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores

STORE = get_typestore(Stores.ROS2_JAZZY)


def count_mcap(bag):
    """Return the message count by topic read with the mcap library (sequentially)."""
    (mcap_file,) = bag.glob('*.mcap')
    counts = {}
    with mcap_file.open('rb') as stream:
        for _, channel, _ in make_reader(stream).iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return counts


@pytest.mark.parametrize('signum, storage, extra', [
    (signal.SIGINT, 'mcap', ['--close-in-handler']),
    (signal.SIGTERM, 'mcap', []),
    (signal.SIGTERM, 'sqlite3', ['--close-in-handler', '--kind', 'rosbags']),
])
def test_signal_leaves_closed_complete_bag(tmp_path, ros_env, signum, storage, extra):
    proc, bag = start_helper(tmp_path, ros_env, '--storage', storage, *extra)
    time.sleep(1.5)
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    report = json.loads(out.strip().splitlines()[-1])
    accepted = report['accepted']
    assert report['info']['dropped'] == 0 and report['info']['error'] is None
    assert report['info']['message_counts'] == accepted
    assert min(accepted.values()) > 500  # it really recorded for a while
    assert (bag / 'metadata.yaml').is_file()
    with AnyReader([bag], default_typestore=STORE) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts == accepted
        seen = {}
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            # position[0] = k: messages 0..n-1 in order on each topic, none lost.
            assert msg.position[0] == seen.get(conn.topic, 0)
            seen[conn.topic] = seen.get(conn.topic, 0) + 1
        assert seen == accepted
    if storage == 'mcap':
        assert count_mcap(bag) == accepted
