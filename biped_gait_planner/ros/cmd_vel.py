"""
``~/cmd_vel`` (geometry_msgs/Twist): the node's input of the velocity walk.

The subscription takes the messages serialised (``raw``) and reads linear.x, linear.y and
angular.z straight from their CDR bytes: a flood of twists costs the executor a few
microseconds each, not a message object each, so it never starves the stream. It is best
effort with a depth of 1 (any publisher matches; only the latest twist counts). A twist
that is not finite is ignored with at most one WARN a second. The logic (the latest
command, the timeout, a plan per step) is the session's :class:`~..stream.velocity.VelocityDriver`,
which a timer ticks at TICK_HZ.
"""

import struct
import time

from geometry_msgs.msg import Twist
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..stream.velocity import VelocityDriver

#: How often the driver looks whether the next step is due (s^-1).
TICK_HZ = 20.0
#: At most one WARN of an ignored (non-finite) twist this often (s).
WARN_EVERY_S = 1.0
#: A serialised Twist: the 4-byte encapsulation header, then 6 float64 (linear, angular).
_TWIST = struct.Struct('<6d')
_TWIST_BIG = struct.Struct('>6d')


def twist_values(data: bytes) -> tuple:
    """Return (linear.x, linear.y, angular.z) of a CDR-serialised geometry_msgs/Twist."""
    layout = _TWIST if data[1] & 1 else _TWIST_BIG   # encapsulation: 0x0001 little-endian
    lx, ly, _, _, _, az = layout.unpack_from(data, 4)
    return lx, ly, az


class CmdVelInput:
    """The ``~/cmd_vel`` subscription and the driver's timer of ``node``."""

    def __init__(self, node, session, params_of):
        self._logger = node.get_logger()
        self.driver = VelocityDriver(session, params_of, self._logger)
        self._last_warn_s = -WARN_EVERY_S
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.BEST_EFFORT)
        node.create_subscription(Twist, '~/cmd_vel', self._on_twist, qos, raw=True,
                                 callback_group=MutuallyExclusiveCallbackGroup())
        node.create_timer(1.0 / TICK_HZ, self._tick,
                          callback_group=MutuallyExclusiveCallbackGroup())
        self._last_error_s = -WARN_EVERY_S

    def _tick(self) -> None:
        """Run on the timer: the driver's tick; an error is logged (rclpy would drop it)."""
        try:
            self.driver.tick()
        except Exception as exc:  # noqa: B902 - a bug must not stop the velocity walk silently
            now = time.monotonic()
            if now - self._last_error_s >= WARN_EVERY_S:
                self._last_error_s = now
                self._logger.error(f'~/cmd_vel: the velocity walk failed to plan: {exc!r}')

    def _on_twist(self, data: bytes) -> None:
        """Run on an executor thread: keep the twist, or warn (at most 1/s) it is ignored."""
        try:
            values = twist_values(data)
        except (struct.error, IndexError):
            values = (float('nan'),) * 3
        if self.driver.on_twist(*values):
            return
        now = time.monotonic()
        if now - self._last_warn_s >= WARN_EVERY_S:
            self._last_warn_s = now
            self._logger.warning(f'~/cmd_vel: ignored a twist that is not finite (linear.x, '
                                 f'linear.y, angular.z) = {values}; {self.driver.ignored} '
                                 'ignored so far')
