"""SIGINT and SIGTERM leave closed bags whose message counts match what a subscriber saw."""

import signal
import time

from harness.node import Client, stamp_ns, start_node, wait_for
from nav_msgs.srv import GetPlan
import pytest
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import JointState

NODE = '/gait_planner'


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM])
def test_signal_closes_the_bag_with_every_message(signum, ros_env, tmp_path):
    bags = tmp_path / 'bags'
    proc = start_node(ros_env, {'stream.rate_hz': 500.0, 'walk.num_steps': 1,
                                'walk.plan_on_startup': False,
                                'record.directory': str(bags)}, tmp_path / 'node.log')
    client = Client(ros_env)
    try:
        cart = client.subscribe(JointState, f'{NODE}/setpoints')
        joints = client.subscribe(JointState, f'{NODE}/joint_setpoints')
        req = GetPlan.Request()
        req.goal.pose.position.x = 0.5
        # Wait until both subscriptions are matched, then plan: every sample is seen.
        pub_ok = client.wait_for_publishers([f'{NODE}/setpoints', f'{NODE}/joint_setpoints'],
                                            20.0)
        assert pub_ok, (tmp_path / 'node.log').read_text()
        time.sleep(0.5)
        assert len(client.call(GetPlan, f'{NODE}/plan', req).plan.poses) > 0
        assert wait_for(lambda: len(cart) > 300, 10.0)
        proc.send_signal(signum)
        assert proc.wait(15) == 0
        time.sleep(0.5)  # in-flight messages
        seen_cart, seen_joints = len(cart), len(joints)
    finally:
        client.close()
        if proc.poll() is None:
            proc.kill()
    folders = [p for p in bags.iterdir() if p.is_dir()]
    assert len(folders) == 1
    with Reader(folders[0]) as reader:  # metadata.yaml written: the bag was closed
        counts = {c.topic: c.msgcount for c in reader.connections}
        stamps = [stamp for c, stamp, _ in reader.messages()
                  if c.topic == f'{NODE}/setpoints']
    assert counts[f'{NODE}/setpoints'] == seen_cart
    assert seen_joints == seen_cart
    # The node's own signal handler stops the stream between samples: the last sample is on
    # both topics and in the bag, or on neither.
    assert counts[f'{NODE}/joint_setpoints'] == seen_joints
    assert counts[f'{NODE}/trajectory'] == 1
    assert stamps == [stamp_ns(m) for m in cart]  # log time = planned stamp, same messages
