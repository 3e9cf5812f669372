"""
The pelvis (the URDF's ``pelvis`` link, at the hip point) from a walk's hip channels.

One piece of code for what the node's ``odom`` -> ``pelvis`` transform, its ``~/odom`` and
``biped_gait verify`` say of the pelvis: the pose is the hip point (``hip_x``, ``hip_y`` of a
3D walk else 0, ``hip_z``) turned by ``hip_yaw`` about +z (a 3D walk; else 0) and pitched by
``hip_pitch`` about the turned y: the quaternion qz(yaw) qy(pitch), which facing +x is SPEC 1's
(0, sin(p/2), 0, cos(p/2)). The twist is the hip's velocity expressed in the pelvis frame
(REP 105: an Odometry twist is in its child frame), and the angular velocity there,
(-yaw' sin p, p', yaw' cos p).

Every function works on floats (``trig=math``: the stream thread) and on numpy arrays
(``trig=numpy``: verify), with the same arithmetic.
"""

import math
from types import ModuleType
from typing import Any, Optional, Sequence, Tuple, Union

import numpy as np

HIP_CHANNELS = ('hip_x', 'hip_y', 'hip_z', 'hip_pitch', 'hip_yaw')
#: A value of the pelvis: a float (one sample) or an array (many samples).
Value = Union[float, np.ndarray]
#: The columns of hip_x, hip_y (None: a sagittal walk), hip_z, hip_pitch and hip_yaw (None:
#: a sagittal walk).
Columns = Tuple[int, Optional[int], int, int, Optional[int]]


def hip_columns(channels: Sequence[str]) -> Columns:
    """
    Return the columns of :data:`HIP_CHANNELS` in ``channels``.

    ``hip_y`` and ``hip_yaw`` are None for a sagittal walk (it has no such channels); the
    others must exist.
    """
    names = tuple(channels)
    y, yaw = (names.index(name) if name in names else None for name in ('hip_y', 'hip_yaw'))
    return names.index('hip_x'), y, names.index('hip_z'), names.index('hip_pitch'), yaw


def _zero(value: Value) -> Value:
    """Return a zero like ``value`` (a float or an array); never -0.0."""
    return value * 0.0 + 0.0


def pelvis_pose(x: Value, y: Value, z: Value, pitch: Value,
                trig: ModuleType = math, yaw: Value = 0.0) -> Tuple[Value, ...]:
    """Return the pelvis pose (x, y, z, qx, qy, qz, qw): the hip point, turned and pitched."""
    sp, cp = trig.sin(0.5 * pitch), trig.cos(0.5 * pitch)
    sz, cz = trig.sin(0.5 * yaw), trig.cos(0.5 * yaw)
    # qz(yaw) qy(pitch); + 0.0: never -0.0 (facing +x the terms with sin(yaw / 2) vanish)
    return x, y, z, 0.0 - sz * sp, cz * sp, sz * cp + 0.0, cz * cp


def pelvis_twist(pitch: Value, vx: Value, vy: Value, vz: Value, pitch_rate: Value,
                 trig: ModuleType = math, yaw: Value = 0.0,
                 yaw_rate: Value = 0.0) -> Tuple[Value, ...]:
    """
    Return the pelvis twist (vx, vy, vz, wx, wy, wz) in the pelvis frame.

    ``vx, vy, vz``: the hip's velocity in the parent frame; the pelvis frame is that frame
    turned by ``yaw`` about z and then by ``pitch`` about y, so the velocity is turned back
    by both. The angular velocity is (yaw rate) e_z + (pitch rate) e_y', in the pelvis frame.
    """
    c, s = trig.cos(pitch), trig.sin(pitch)
    cz, sz = trig.cos(yaw), trig.sin(yaw)
    ux, uy = cz * vx + sz * vy, cz * vy - sz * vx   # Rz(-yaw) v
    return (c * ux - s * vz, uy, s * ux + c * vz, 0.0 - yaw_rate * s, pitch_rate,
            yaw_rate * c + 0.0)


def pelvis_odometry(position: Sequence[Any], velocity: Sequence[Any], columns: Columns,
                    trig: ModuleType = math) -> Tuple[Tuple[Value, ...], Tuple[Value, ...]]:
    """
    Return (pose, twist) of the pelvis at a sample: 7 and 6 values (see above).

    Parameters
    ----------
    position, velocity : sequence
        A sample's channel values (a row), or per channel arrays (the transposed (n, c)
        samples), indexed by ``columns``.
    columns : tuple
        :func:`hip_columns` of the walk's channels.
    trig : module
        ``math`` for floats, ``numpy`` for arrays.

    """
    ix, iy, iz, ip, iyaw = columns
    pitch = position[ip]
    y, vy = (_zero(pitch), _zero(pitch)) if iy is None else (position[iy], velocity[iy])
    yaw, yaw_rate = (_zero(pitch), _zero(pitch)) if iyaw is None else (position[iyaw],
                                                                       velocity[iyaw])
    return (pelvis_pose(position[ix], y, position[iz], pitch, trig, yaw),
            pelvis_twist(pitch, velocity[ix], vy, velocity[iz], velocity[ip], trig, yaw,
                         yaw_rate))
