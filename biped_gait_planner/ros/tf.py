"""
The ``odom`` -> ``pelvis`` transform for RViz's RobotModel, when tf2_msgs can be imported.

The PyPI wheels have no tf2_msgs: then nothing is broadcast and one INFO line says so. The
setpoint topics carry every sample; the transform follows the sample streamed last.
"""

from .convert import pelvis_transform
from ..core.pelvis import hip_columns

TF_RATE_HZ = 50.0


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
        ix, iy, iz, ip, iyaw = hip_columns(active.plan.channels)
        msg = TFMessage()
        msg.transforms = [pelvis_transform(active.info.frame_id, active.stamp_ns(k),
                                           position[ix], position[iz], position[ip],
                                           hip_y_m=0.0 if iy is None else position[iy],
                                           hip_yaw_rad=0.0 if iyaw is None else position[iyaw])]
        publisher.publish(msg)
    node.create_timer(1.0 / TF_RATE_HZ, publish)
    return True
