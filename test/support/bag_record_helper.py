"""
Record synthetic JointState messages with BagRecorder until a signal (test helper process).

Usage: ``python bag_record_helper.py DIRECTORY [--storage S] [--rate HZ]
[--kind rclpy|rosbags] [--close-in-handler] [--max-messages N]``.

It writes message k on ``/gait_planner/setpoints`` and ``/gait_planner/joint_setpoints`` at
``rate`` Hz each, with ``position[0] = k``, header stamp and log time = the wall clock at the call
of ``write``.  It prints ``READY <bag path>`` once recording runs.  On SIGINT or SIGTERM it closes
the bag (in the handler with ``--close-in-handler``, else in the main loop) and prints one
JSON line ``{"accepted": {topic: n}, "info": {...}}``; ``accepted`` counts the ``write`` calls
that returned True.
"""

import argparse
import json
import signal
import sys
import time

from biped_gait_planner.bag.qos import QosSpec
from biped_gait_planner.bag.recorder import BagRecorder

TOPICS = ('/gait_planner/setpoints', '/gait_planner/joint_setpoints')
NAMES = {TOPICS[0]: [f'c{i}' for i in range(9)], TOPICS[1]: [f'j{i}' for i in range(6)]}


def make_factory(kind):
    """Return ``make(topic, k, stamp_ns)`` building a JointState of the chosen kind."""
    if kind == 'rclpy':
        from sensor_msgs.msg import JointState

        def make(topic, k, stamp_ns):
            msg = JointState()
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 10**9)
            msg.header.frame_id = 'odom'
            msg.name = NAMES[topic]
            msg.position = [float(k)] + [0.5] * (len(NAMES[topic]) - 1)
            msg.velocity = [0.25] * len(NAMES[topic])
            return msg
        return make
    import numpy as np
    from rosbags.typesys import get_typestore, Stores
    store = get_typestore(Stores.ROS2_JAZZY)
    joint_state = store.types['sensor_msgs/msg/JointState']
    header = store.types['std_msgs/msg/Header']
    stamp_cls = store.types['builtin_interfaces/msg/Time']

    def make(topic, k, stamp_ns):
        n = len(NAMES[topic])
        sec, nsec = divmod(stamp_ns, 10**9)
        position = np.full(n, 0.5)
        position[0] = k
        return joint_state(header(stamp_cls(sec, nsec), 'odom'), NAMES[topic], position,
                           np.full(n, 0.25), np.zeros(0))
    return make


def main():
    """Record until SIGINT/SIGTERM (or ``--max-messages``), then close and report."""
    parser = argparse.ArgumentParser()
    parser.add_argument('directory')
    parser.add_argument('--storage', default='mcap')
    parser.add_argument('--rate', type=float, default=1000.0)
    parser.add_argument('--kind', default='rclpy', choices=('rclpy', 'rosbags'))
    parser.add_argument('--close-in-handler', action='store_true')
    parser.add_argument('--max-messages', type=int, default=0)
    args = parser.parse_args()

    make = make_factory(args.kind)
    rec = BagRecorder(args.directory, storage=args.storage,
                      custom_data={'helper': 'bag_record_helper', 'rate_hz': str(args.rate)})
    for topic in TOPICS:
        rec.add_topic(topic, 'sensor_msgs/msg/JointState', QosSpec('reliable', 'volatile', 10))
    stop = []

    def on_signal(signum, frame):
        stop.append(signum)
        if args.close_in_handler:
            rec.close(summary={'signal': signum})

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    accepted = dict.fromkeys(TOPICS, 0)
    print(f'READY {rec.path}', flush=True)
    period_ns = int(1e9 / args.rate)
    start = time.monotonic_ns()
    k = 0
    while not stop and (not args.max_messages or k < args.max_messages):
        deadline = start + k * period_ns
        delay = deadline - time.monotonic_ns()
        if delay > 0:
            time.sleep(delay / 1e9)
        for topic in TOPICS:
            stamp = time.time_ns()
            if rec.write(topic, stamp, make(topic, k, stamp)):
                accepted[topic] += 1
        k += 1
    info = rec.close(summary={'signal': stop[0] if stop else None, 'iterations': k})
    print(json.dumps({'accepted': accepted, 'info': {
        'path': info.path, 'message_counts': info.message_counts, 'dropped': info.dropped,
        'error': info.error}}), flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
