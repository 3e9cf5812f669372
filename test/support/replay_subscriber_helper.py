"""
Subscribe to replayed topics and report what arrived (test helper process).

Usage: ``python replay_subscriber_helper.py SPEC_JSON`` where the JSON maps topic ->
``[msgtype, reliability, durability, expected_count]``.  It prints ``READY`` once subscribed, then
one JSON line when every topic has its expected count or after ``--idle-s`` seconds without
messages: ``{topic: {"count": n, "first": [...], "arrival_s": [first, last]}}`` where ``first``
holds ``position[0]`` of JointStates (or the pose count of Paths) in arrival order.
"""

import argparse
import json
import os
import sys
import time

from biped_gait_planner.ros.replay import message_class
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def main():
    """Subscribe, count, report."""
    parser = argparse.ArgumentParser()
    parser.add_argument('spec')
    parser.add_argument('--idle-s', type=float, default=5.0)
    parser.add_argument('--timeout-s', type=float, default=150.0)
    args = parser.parse_args()
    spec = json.loads(args.spec)
    rclpy.init()
    node = rclpy.create_node('replay_subscriber')
    seen = {topic: {'count': 0, 'first': [], 'arrival_s': []} for topic in spec}
    last = [time.monotonic()]

    def callback(topic):
        def on_message(msg):
            now = time.monotonic()
            entry = seen[topic]
            entry['count'] += 1
            if hasattr(msg, 'position'):
                entry['first'].append(msg.position[0] if len(msg.position) else None)
            elif hasattr(msg, 'poses'):
                entry['first'].append(len(msg.poses))
            entry['arrival_s'] = [entry['arrival_s'][0] if entry['arrival_s'] else now, now]
            last[0] = now
        return on_message

    subs = []
    for topic, (msgtype, reliability, durability, _) in spec.items():
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=5000,
            reliability=(ReliabilityPolicy.BEST_EFFORT if reliability == 'best_effort'
                         else ReliabilityPolicy.RELIABLE),
            durability=(DurabilityPolicy.TRANSIENT_LOCAL if durability == 'transient_local'
                        else DurabilityPolicy.VOLATILE))
        subs.append(node.create_subscription(message_class(msgtype), topic, callback(topic), qos))
    print('READY', flush=True)
    start = time.monotonic()
    done_at = None
    executor = SingleThreadedExecutor()  # one executor for the whole run: spin_once(node)
    executor.add_node(node)              # would add and remove the node on every call
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.05)
            now = time.monotonic()
            if done_at is None and all(seen[t]['count'] >= spec[t][3] for t in spec):
                done_at = now  # keep listening a little: extra messages would show
            idle = now - last[0] > args.idle_s
            if (done_at is not None and now - done_at > 0.5) or idle \
                    or now - start > args.timeout_s:
                break
    finally:
        print(json.dumps(seen), flush=True)
    # The DDS teardown (remove_node, destroy_node, shutdown) has hung past the test's 240 s
    # once on a loaded machine, after this helper had printed all it had seen: the figures
    # are out, so the process ends here and the participant goes with it.
    sys.stderr.flush()
    os._exit(0)


if __name__ == '__main__':
    sys.exit(main())
