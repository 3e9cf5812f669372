"""
The walk's frame: a walk planned facing +x, placed at the heading its robot starts at.

A 3D walk is planned in a frame turned by its start heading about the world's z axis
(``WalkPlan.heading_rad``): there the robot starts facing +x and every rule of the planner
holds as it does facing +x. What a walk shows the world (its channels, the ZMP, its paths)
is turned back by the heading: the ankles' and the hip's (x, y) turn about the origin, the
headings (``..._yaw``) gain it; joints and efforts do not change (a rigid turn about the
vertical changes no joint angle and no torque). A heading of 0 is the identity, bit for bit:
nothing is computed.
"""

import math
from typing import Tuple, TypeVar

import numpy as np
import numpy.typing as npt

#: A coordinate: a float, or an array of them (the same arithmetic for both).
Value = TypeVar('Value', float, npt.NDArray[np.float64])

#: The (x, y) column pairs turned, in a 3D walk's channels: left ankle, right ankle, hip.
XY_COLUMNS = ((0, 9), (3, 10), (6, 11))
#: The heading columns (left foot, right foot, pelvis).
YAW_COLUMNS = (12, 13, 14)


def to_local(heading_rad: float, x: float, y: float) -> Tuple[float, float]:
    """Return the world point (x, y) in the frame turned by ``heading_rad``."""
    if not heading_rad:
        return x, y
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    return c * x + s * y, c * y - s * x


def to_world_xy(heading_rad: float, x: Value, y: Value) -> Tuple[Value, Value]:
    """Return the frame's point(s) (x, y) in the world (floats or arrays)."""
    if not heading_rad:
        return x, y
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    return c * x - s * y, s * x + c * y


def to_world(heading_rad: float, values: npt.NDArray[np.float64],
             position: bool) -> npt.NDArray[np.float64]:
    """
    Return Cartesian samples (n, 15) of the frame in the world (a new array).

    ``position``: positions gain the heading in the yaw columns; velocities and
    accelerations only turn.
    """
    out = np.array(values, dtype=float)
    if not heading_rad:
        return out
    for cx, cy in XY_COLUMNS:
        out[:, cx], out[:, cy] = to_world_xy(heading_rad, values[:, cx], values[:, cy])
    if position:
        out[:, list(YAW_COLUMNS)] += heading_rad
    return out
