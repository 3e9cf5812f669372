"""
Tests of replay_bag: a subscriber process receives every replayed message, with its QoS and timing.

The bag is written with BagRecorder (two 200 Hz JointState streams over 1.5 s, a transient-local
Path, best-effort diagnostics); the replay runs in this process (rclpy, isolated domain) and a
separate rclpy process subscribes and reports counts, order and arrival times.
"""

import json
from pathlib import Path
import subprocess
import sys

from biped_gait_planner.bag.errors import BagError, BagReadError
from biped_gait_planner.bag.qos import QosSpec
from biped_gait_planner.bag.recorder import BagRecorder
from biped_gait_planner.ros.replay import qos_profile, replay_bag, RosMessageConverter
import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from rosbags.typesys import get_typestore, Stores

HELPER = Path(__file__).parent / 'support' / 'replay_subscriber_helper.py'
ROOT = Path(__file__).resolve().parents[1]
STORE = get_typestore(Stores.ROS2_JAZZY)
SETPOINTS = '/gait_planner/setpoints'
JOINTS = '/gait_planner/joint_setpoints'
HIP_PATH = '/gait_planner/hip_path'
DIAGNOSTICS = '/diagnostics'
N = 300
PERIOD_NS = 5_000_000


def rosbags_joint_state(k, n):
    """Return a rosbags JointState with position[0] = k."""
    js = STORE.types['sensor_msgs/msg/JointState']
    header = STORE.types['std_msgs/msg/Header']
    stamp = STORE.types['builtin_interfaces/msg/Time']
    position = np.full(n, 0.5)
    position[0] = k
    return js(header(stamp(10, k * PERIOD_NS), 'odom'), [f'c{i}' for i in range(n)], position,
              np.zeros(n), np.zeros(0))


def make_bag(directory):
    """Record the test bag; return its path and message counts."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path as PathMsg
    rec = BagRecorder(directory)
    # The node's depth (1000): with 10, a subscriber 25 ms behind on a busy machine lost samples
    rec.add_topic(SETPOINTS, 'sensor_msgs/msg/JointState', QosSpec('reliable', 'volatile', 1000))
    rec.add_topic(JOINTS, 'sensor_msgs/msg/JointState', QosSpec('reliable', 'volatile', 1000))
    rec.add_topic(HIP_PATH, 'nav_msgs/msg/Path', QosSpec('reliable', 'transient_local', 1))
    rec.add_topic(DIAGNOSTICS, 'diagnostic_msgs/msg/DiagnosticArray',
                  QosSpec('best_effort', 'volatile', 10))
    t0 = 10**9
    path = PathMsg()
    path.poses = [PoseStamped() for _ in range(4)]
    rec.write(HIP_PATH, t0, path)
    for k in range(N):
        rec.write(SETPOINTS, t0 + k * PERIOD_NS, rosbags_joint_state(k, 9))
        rec.write(JOINTS, t0 + k * PERIOD_NS, rosbags_joint_state(k, 6))
        if k % 100 == 0:
            diag = DiagnosticArray(status=[DiagnosticStatus(level=DiagnosticStatus.OK,
                                                            name=f'd{k}')])
            rec.write(DIAGNOSTICS, t0 + k * PERIOD_NS, diag)
    info = rec.close()
    return rec.path, info.message_counts


def start_subscriber(env, spec):
    """Start the subscriber helper; return it once it is subscribed."""
    env = dict(env)
    env['PYTHONPATH'] = str(ROOT) + (':' + env['PYTHONPATH'] if env.get('PYTHONPATH') else '')
    proc = subprocess.Popen([sys.executable, str(HELPER), json.dumps(spec), '--idle-s', '4'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    line = proc.stdout.readline()
    if line.strip() != 'READY':
        proc.kill()
        raise AssertionError(f'subscriber did not start: {line!r} {proc.stderr.read()}')
    return proc


@pytest.mark.parametrize('raw, loops', [(False, 1), (True, 2)])
def test_subscriber_receives_the_replay(tmp_path, ros_isolation, raw, loops):
    bag, counts = make_bag(tmp_path)
    prefix = '/replay'
    spec = {
        prefix + SETPOINTS: ['sensor_msgs/msg/JointState', 'reliable', 'volatile',
                             loops * counts[SETPOINTS]],
        prefix + JOINTS: ['sensor_msgs/msg/JointState', 'reliable', 'volatile',
                          loops * counts[JOINTS]],
        prefix + HIP_PATH: ['nav_msgs/msg/Path', 'reliable', 'transient_local', loops],
        prefix + DIAGNOSTICS: ['diagnostic_msgs/msg/DiagnosticArray', 'best_effort',
                               'volatile', loops * counts[DIAGNOSTICS]],
    }
    proc = start_subscriber(ros_isolation, spec)
    try:
        result = replay_bag(bag, rate=2.0, loop=loops > 1, max_loops=loops, topic_prefix=prefix,
                            wait_for_subscribers=1, wait_timeout_s=15.0, raw=raw,
                            start_delay_s=2.0)  # both ends matched before the first message
        out, err = proc.communicate(timeout=240)  # the helper gives up after 150 s
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    seen = json.loads(out.strip().splitlines()[-1])
    assert result.loops == loops and not result.interrupted
    assert result.published == {prefix + t: loops * c for t, c in counts.items()}
    assert {t: v['count'] for t, v in seen.items()} == result.published
    expected_order = [float(k) for k in range(N)] * loops
    assert seen[prefix + SETPOINTS]['first'] == expected_order
    assert seen[prefix + JOINTS]['first'] == expected_order
    assert seen[prefix + HIP_PATH]['first'] == [4] * loops
    # Pacing: one pass spans (N - 1) * 5 ms of log time, replayed at twice the speed, so the
    # replay cannot end sooner (a lower bound holds on a busy machine; lateness is the bench's).
    span = (N - 1) * PERIOD_NS / 1e9 / 2.0
    assert result.duration_s > loops * span - 0.05


def test_converter_builds_rclpy_messages():
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory
    convert = RosMessageConverter()
    js = convert(JointState, rosbags_joint_state(7, 3))
    assert isinstance(js, JointState) and list(js.position) == [7.0, 0.5, 0.5]
    assert js.header.stamp.nanosec == 7 * PERIOD_NS and js.name == ['c0', 'c1', 'c2']
    traj_cls = STORE.types['trajectory_msgs/msg/JointTrajectory']
    point_cls = STORE.types['trajectory_msgs/msg/JointTrajectoryPoint']
    duration = STORE.types['builtin_interfaces/msg/Duration']
    header = STORE.types['std_msgs/msg/Header']
    stamp = STORE.types['builtin_interfaces/msg/Time']
    point = point_cls(np.array([1.0, 2.0]), np.array([3.0, 4.0]), np.array([5.0, 6.0]),
                      np.zeros(0), duration(1, 500))
    traj = convert(JointTrajectory, traj_cls(header(stamp(1, 2), 'odom'), ['a', 'b'], [point]))
    assert traj.points[0].time_from_start.nanosec == 500
    assert list(traj.points[0].accelerations) == [5.0, 6.0]
    status = STORE.types['diagnostic_msgs/msg/DiagnosticStatus']
    key_value = STORE.types['diagnostic_msgs/msg/KeyValue']
    array = STORE.types['diagnostic_msgs/msg/DiagnosticArray']
    diag = convert(DiagnosticArray, array(header(stamp(0, 0), ''), [
        status(2, 'n', 'm', 'hw', [key_value('k', 'v')])]))
    assert diag.status[0].level == b'\x02' and diag.status[0].values[0].value == 'v'
    qos = qos_profile(QosSpec('best_effort', 'transient_local', 3))
    assert qos.reliability == ReliabilityPolicy.BEST_EFFORT
    assert qos.durability == DurabilityPolicy.TRANSIENT_LOCAL and qos.depth == 3


def test_replay_errors(tmp_path):
    with pytest.raises(BagReadError, match='no such bag'):
        replay_bag(tmp_path / 'missing')
    bag, _ = make_bag(tmp_path)
    with pytest.raises(BagError, match='rate = 0'):
        replay_bag(bag, rate=0)
    with pytest.raises(BagReadError, match="no topic '/nothing'"):
        replay_bag(bag, topics=['/nothing'])
