"""
Start the gait_planner node as its own process and talk to it with rclpy.

Used by the node and reliability tests and by ``bench/bench_node.py``.
"""

import os
from pathlib import Path
import shutil
import struct
import subprocess
import sys
import threading
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

ROOT = Path(__file__).resolve().parents[1]
TABLE1 = ROOT / 'config' / 'table1.yaml'
#: After a service is first seen: time for its server to match this client's response reader.
DISCOVERY_GRACE_S = 0.2


def node_command():
    """Return the command that starts the node: the entry point if installed, else -m."""
    script = Path(sys.executable).with_name('gait_planner')
    if script.exists():
        return [str(script)]
    found = shutil.which('gait_planner')
    if found and Path(found).parent == Path(sys.executable).parent:
        return [found]
    return [sys.executable, '-m', 'biped_gait_planner.ros.node']


def start_node(env, overrides, log_path):
    """Start the node with config/table1.yaml and ``-p`` overrides; return the Popen."""
    env = dict(env)
    env['PYTHONPATH'] = os.pathsep.join(filter(None, [str(ROOT), env.get('PYTHONPATH')]))
    cmd = node_command() + ['--ros-args', '--params-file', str(TABLE1)]
    for name, value in overrides.items():
        cmd += ['-p', f'{name}:={value}']
    log = open(log_path, 'w')
    return subprocess.Popen(cmd, env=env, cwd=str(ROOT), stdout=log, stderr=subprocess.STDOUT)


def qos(depth=1000, transient=False):
    """Return a reliable keep-last QoS (transient-local for the plan topics)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=(DurabilityPolicy.TRANSIENT_LOCAL if transient
                                  else DurabilityPolicy.VOLATILE))


def stamp_ns(msg):
    """Return the header stamp of a message in ns."""
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


class Client:
    """An rclpy node in the test process, spun by a background thread."""

    def __init__(self, env, name='test_client'):
        for key in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_LOG_DIR'):
            os.environ[key] = env[key]
        self.context = rclpy.Context()
        # The domain is the context's own: the process environment keeps the session's.
        rclpy.init(context=self.context, domain_id=int(env['ROS_DOMAIN_ID']))
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.lock = threading.Lock()
        self._clients = {}
        self._stop = False
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        while not self._stop and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def subscribe(self, msg_type, topic, depth=1000, transient=False):
        """Subscribe and return the list the messages are appended to."""
        box = []

        def cb(msg):
            with self.lock:
                box.append(msg)
        self.node.create_subscription(msg_type, topic, cb, qos(depth, transient))
        return box

    def subscribe_stamps(self, msg_type, topic, depth=1000):
        """
        Subscribe and return the list the messages' header stamps (ns) are appended to.

        The messages are not deserialised (the stamp is read from the CDR bytes), so this
        process keeps up with a 1 kHz stream on a busy machine: a reader that falls more than
        the writer's history behind loses samples, which the node did publish.
        """
        box = []

        def cb(data):
            # CDR: a 4-byte encapsulation header (byte 1: 1 = little endian), then the stamp.
            sec, nanosec = struct.unpack_from('<iI' if data[1] == 1 else '>iI', data, 4)
            with self.lock:
                box.append(sec * 1_000_000_000 + nanosec)
        self.node.create_subscription(msg_type, topic, cb, qos(depth), raw=True)
        return box

    def wait_for_publishers(self, topics, timeout: float = 30.0) -> bool:
        """Wait until each of ``topics`` has a publisher (the node is up); return whether."""
        return bool(wait_for(lambda: all(self.node.count_publishers(t) > 0 for t in topics),
                             timeout))

    def service_client(self, srv_type, name, timeout=20.0, kept=None):
        """
        Return this node's client of the service ``name``, once the service is there.

        ``kept``: the dict the clients are kept in (default: this Client's own; a caller
        that wants clients of its own, as several concurrent callers do, passes its dict).

        Each service's client is made at its first use and kept. Fast DDS drops a response
        when the server has not yet matched the client's response reader 100 ms after the
        request came ("failed to send response (timeout)": the call is never answered), so a
        client is not made anew for each call, and one that had to wait for the service (new,
        or the node restarted) waits DISCOVERY_GRACE_S more for that match.
        """
        kept = self._clients if kept is None else kept
        with self.lock:
            client = kept.get((srv_type, name))
            if client is None:
                client = kept[(srv_type, name)] = self.node.create_client(srv_type, name)
        if not client.service_is_ready():
            if not client.wait_for_service(timeout_sec=timeout):
                raise TimeoutError(f'service {name} not available')
            time.sleep(DISCOVERY_GRACE_S)
        return client

    def call(self, srv_type, name, request, timeout=20.0):
        """Call a service and return the response (raise on timeout)."""
        future = self.service_client(srv_type, name, timeout).call_async(request)
        end = time.monotonic() + timeout
        while not future.done():
            if time.monotonic() > end:
                raise TimeoutError(f'service {name} did not answer')
            time.sleep(0.01)
        return future.result()

    def close(self):
        """Stop spinning and shut the context down."""
        self._stop = True
        # Destroying the node while the spin thread is still in spin_once crashes rclpy (a
        # segfault of the whole pytest process, seen with two CPU hogs): wait for it.
        self._thread.join(60.0)
        if self._thread.is_alive():
            return  # leave it to the process exit rather than crash
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def wait_for(predicate, timeout, step=0.02):
    """Wait until ``predicate()`` is true; return its last value."""
    end = time.monotonic() + timeout
    value = predicate()
    while not value and time.monotonic() < end:
        time.sleep(step)
        value = predicate()
    return value


def caught_up(client: Client, first: list, second: list, timeout: float = 30.0) -> tuple:
    """
    Copy two streams that ``client`` receives, the second caught up with the first.

    The node publishes each sample on ``~/setpoints`` and then on ``~/joint_setpoints`` with
    the same stamp, and this process takes them from two readers in turns. Copies of both
    made at one moment may hold a sample of the first whose twin is still on its way (with two
    CPU hogs the last ``~/setpoints`` sample was copied while its joint sample was not yet
    received, 1 run in 6): the first is copied, then the second once it has reached the
    first's last stamp (each stream arrives in order, reliable).

    Parameters
    ----------
    client : Client
        The client whose :meth:`Client.subscribe` lists ``first`` and ``second`` are.
    first, second : list
        Received messages with a header, in stamp order (``second`` published after ``first``).
    timeout : float
        How long to wait (s) for ``second`` to reach the last stamp of ``first``.

    Returns
    -------
    tuple of list
        Copies of ``first`` and ``second``.

    Raises
    ------
    TimeoutError
        If ``second`` does not reach the last stamp copied of ``first`` in time.

    """
    with client.lock:
        head = list(first)
    if head:
        last = stamp_ns(head[-1])
        if not wait_for(lambda: bool(second) and stamp_ns(second[-1]) >= last, timeout):
            got = stamp_ns(second[-1]) if second else None
            raise TimeoutError(f'the second stream stopped at stamp {got}, before {last}')
    with client.lock:
        return head, list(second)


def stop_node(proc, client, timeout_s=20.0):
    """Close the test's client, then SIGTERM the node (SIGKILL if it does not exit)."""
    client.close()
    proc.terminate()
    try:
        proc.wait(timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
