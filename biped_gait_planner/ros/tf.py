"""
The ``odom`` -> ``pelvis`` transform for RViz's RobotModel, when tf2_msgs can be imported.

The PyPI wheels have no tf2_msgs: then nothing is broadcast and one INFO line says so. The
setpoint topics carry every sample; the transform follows the sample streamed last.
"""

from .convert import pelvis_transform
from ..core.walk import CARTESIAN_CHANNELS

TF_RATE_HZ = 50.0
HIP_POSE = tuple(CARTESIAN_CHANNELS.index(c) for c in ('hip_x', 'hip_z', 'hip_pitch'))


def hip_y_column(plan):
    """Return the column of ``hip_y`` in a plan's samples (None: a sagittal walk)."""
    channels = tuple(plan.channels)
    return channels.index('hip_y') if 'hip_y' in channels else None


def start_pelvis_tf(node, streamer) -> bool:
    """Broadcast odom -> pelvis on ``/tf`` at TF_RATE_HZ from ``node``; False without tf2_msgs."""
    try:
        from tf2_msgs.msg import TFMessage
    except ImportError:
        node.get_logger().info('no TF: tf2_msgs is not installed (a ROS installation has it), '
                               'so odom -> pelvis is not broadcast; RViz RobotModel needs it, '
                               'the topics do not')
        return False
    publisher = node.create_publisher(TFMessage, '/tf', 10)

    def publish():
        """Run on the executor (timer): the pelvis at the sample streamed last."""
        active, next_k, _, running = streamer.position()
        if active is None or not running:
            return
        k = max(next_k - 1, 0)
        position = active.row(k)[0]
        y = hip_y_column(active.plan)
        msg = TFMessage()
        msg.transforms = [pelvis_transform(active.info.frame_id, active.stamp_ns(k),
                                           *(position[i] for i in HIP_POSE),
                                           hip_y_m=0.0 if y is None else position[y])]
        publisher.publish(msg)
    node.create_timer(1.0 / TF_RATE_HZ, publish)
    return True
