#!/usr/bin/env python3
"""
Lean measuring processes of the benchmarks: a raw stream subscriber and an rclpy timer.

Each runs as its own process (started by ``bench/bench_node.py`` with the venv's python), on
one persistent ``SingleThreadedExecutor``, and prints one JSON line: its window ``t0_ns`` ..
``t1_ns`` (system clock, the clock of the node's stamps and of rclpy's timers) and, for each
event, a planned time and the time it happened (``time.time_ns()``):

- ``stream TOPIC RATE WINDOW_S``: a raw subscription (no deserialisation: the header stamp is
  read from the CDR bytes); the events are the samples, planned time = their header stamp,
  time = when the callback received them. The window starts 2 s after the first sample (past
  the node's start-up) and is followed by 0.5 s in which late samples of the window still
  count.
- ``timer RATE WINDOW_S``: an rclpy timer (the baseline); planned time = the slot it served
  (the timer's next call time before the call, read in the previous callback), time = when
  its callback ran. Slots that rcl skipped (it serves the latest slot due) never run.
- ``publisher RATE DURATION_S``: the baseline of the stream, the same timer publishing a
  ``JointState`` of 12 joints on ``/bench_publisher/setpoints`` (stamp = the slot it serves)
  until killed or for ``DURATION_S``; prints nothing. A ``stream`` probe measures it the way it
  measures the node: the same path through DDS to a subscriber in another process.

``--fifo PRIORITY`` runs the process SCHED_FIFO (every thread: set before rclpy starts any).
``bench/benchlib.py``'s :func:`grid_figures` turns the output into figures.
"""

import argparse
import json
import os
import struct
import sys
import time

WARMUP_S = 2.0
GRACE_S = 0.5
START_TIMEOUT_S = 30.0


def _spin(executor, until_ns):
    while time.time_ns() < until_ns:
        executor.spin_once(timeout_sec=0.05)


def stream(args, rclpy):
    """Subscribe raw to ``args.topic``; return the window and (stamp, receive time) pairs."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    node = rclpy.create_node('bench_stream_probe')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    stamps, received = [], []
    unpack = struct.Struct('<iI').unpack_from
    clock = time.time_ns

    def on_sample(data):
        now = clock()
        # CDR: a 4-byte encapsulation header (byte 1: 1 = little endian), then the stamp.
        sec, nanosec = unpack(data, 4) if data[1] == 1 else struct.unpack_from('>iI', data, 4)
        stamps.append(sec * 1_000_000_000 + nanosec)
        received.append(now)
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
    node.create_subscription(JointState, args.topic, on_sample, qos, raw=True)
    deadline = time.monotonic() + START_TIMEOUT_S
    while not stamps:
        if time.monotonic() > deadline:
            raise SystemExit(f'probe: no sample on {args.topic} within {START_TIMEOUT_S} s')
        executor.spin_once(timeout_sec=0.05)
    t0 = received[0] + int(WARMUP_S * 1e9)
    t1 = t0 + int(args.window_s * 1e9)
    _spin(executor, t1 + int(GRACE_S * 1e9))
    return t0, t1, stamps, received


def _timed(node, rate, serve):
    """
    Create an rclpy timer at ``rate`` on ``node`` calling ``serve(slot_ns, now_ns)``.

    ``slot_ns`` is the slot the call serves (from its second call on): rcl advanced its next
    call time before the previous callback, read there against this process's clock (within
    microseconds) and snapped to the grid of the first reading, so the slots are exact
    multiples of the period apart.
    """
    state = {'next': None}
    clock = time.time_ns
    period = int(round(1e9 / rate))

    def on_tick():
        now = clock()
        if state['next'] is not None:
            serve(state['next'], now)
        before = clock()
        until = handle.time_until_next_call()
        estimate = (before + clock()) // 2 + until
        anchor = state.setdefault('anchor', estimate)
        state['next'] = anchor + round((estimate - anchor) / period) * period
    handle = node.create_timer(1.0 / rate, on_tick)
    return handle


def timer(args, rclpy):
    """Run an rclpy timer at ``args.rate``; return the window and (slot, callback time)."""
    from rclpy.executors import SingleThreadedExecutor
    node = rclpy.create_node('bench_timer_probe')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    slots, called = [], []

    def serve(slot, now):
        slots.append(slot)
        called.append(now)
    _timed(node, args.rate, serve)
    clock = time.time_ns
    start = clock()
    t0 = start + int(WARMUP_S * 1e9)
    t1 = t0 + int(args.window_s * 1e9)
    _spin(executor, t1 + int(GRACE_S * 1e9))
    return t0, t1, slots, called


def publisher(args, rclpy):
    """Publish a 12-joint ``JointState`` stamped with each slot of an rclpy timer."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    node = rclpy.create_node('bench_publisher')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
    pub = node.create_publisher(JointState, '~/setpoints', qos)
    msg = JointState()
    msg.name = [f'joint_{i}' for i in range(12)]
    msg.position = [0.0] * 12
    msg.velocity = [0.0] * 12

    def serve(slot, _now):
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(slot, 1_000_000_000)
        pub.publish(msg)
    _timed(node, args.rate, serve)
    _spin(executor, time.time_ns() + int(args.duration_s * 1e9))
    return None


def main(argv=None):
    """Measure and print the JSON line; return the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--fifo', type=int, default=0, help='SCHED_FIFO priority (0: none)')
    sub = parser.add_subparsers(dest='kind', required=True)
    s = sub.add_parser('stream')
    s.add_argument('topic')
    s.add_argument('rate', type=float)
    s.add_argument('window_s', type=float)
    t = sub.add_parser('timer')
    t.add_argument('rate', type=float)
    t.add_argument('window_s', type=float)
    p = sub.add_parser('publisher')
    p.add_argument('rate', type=float)
    p.add_argument('duration_s', type=float)
    args = parser.parse_args(argv)
    fifo = False
    if args.fifo:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.fifo))
            fifo = True
        except (OSError, AttributeError) as exc:
            print(f'probe: --fifo {args.fifo}: not applied ({exc})', file=sys.stderr)
    import rclpy
    rclpy.init()
    try:
        if args.kind == 'publisher':
            return publisher(args, rclpy) or 0
        t0, t1, planned, happened = (stream if args.kind == 'stream' else timer)(args, rclpy)
    finally:
        rclpy.try_shutdown()
    print(json.dumps({'t0_ns': t0, 't1_ns': t1, 'planned_ns': planned, 'at_ns': happened,
                      'fifo': fifo}))
    return 0


if __name__ == '__main__':
    sys.exit(main())
