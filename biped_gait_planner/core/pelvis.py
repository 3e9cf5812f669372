"""
The pelvis (the URDF's ``pelvis`` link, at the hip point) from a walk's hip channels.

One piece of code for what the node's ``odom`` -> ``pelvis`` transform, its ``~/odom`` and
``biped_gait verify`` say of the pelvis: the pose is the hip point (``hip_x``, ``hip_y`` of a
3D walk else 0, ``hip_z``) pitched by ``hip_pitch`` about +y (SPEC 1: the quaternion
(0, sin(p/2), 0, cos(p/2))); the twist is the hip's velocity expressed in the pelvis frame
(REP 105: an Odometry twist is in its child frame), and the pitch rate about +y.

The walk goes straight along x (no heading yet), so the pelvis only ever rotates about y.
Every function works on floats (``trig=math``: the stream thread) and on numpy arrays
(``trig=numpy``: verify), with the same arithmetic.
"""

import math
from types import ModuleType
from typing import Any, Optional, Sequence, Tuple, Union

import numpy as np

HIP_CHANNELS = ('hip_x', 'hip_y', 'hip_z', 'hip_pitch')
#: A value of the pelvis: a float (one sample) or an array (many samples).
Value = Union[float, np.ndarray]
#: The columns of hip_x, hip_y (None: a sagittal walk), hip_z and hip_pitch.
Columns = Tuple[int, Optional[int], int, int]


def hip_columns(channels: Sequence[str]) -> Columns:
    """
    Return the columns of ``hip_x``, ``hip_y``, ``hip_z`` and ``hip_pitch`` in ``channels``.

    ``hip_y`` is None for a sagittal walk (it has no such channel); the others must exist.
    """
    names = tuple(channels)
    y = names.index('hip_y') if 'hip_y' in names else None
    return names.index('hip_x'), y, names.index('hip_z'), names.index('hip_pitch')


def _zero(value: Value) -> Value:
    """Return a zero like ``value`` (a float or an array); never -0.0."""
    return value * 0.0 + 0.0


def pelvis_pose(x: Value, y: Value, z: Value, pitch: Value,
                trig: ModuleType = math) -> Tuple[Value, ...]:
    """Return the pelvis pose (x, y, z, qx, qy, qz, qw): the hip point, pitched about +y."""
    half = 0.5 * pitch
    zero = _zero(pitch)
    return x, y, z, zero, trig.sin(half), zero, trig.cos(half)


def pelvis_twist(pitch: Value, vx: Value, vy: Value, vz: Value, pitch_rate: Value,
                 trig: ModuleType = math) -> Tuple[Value, ...]:
    """
    Return the pelvis twist (vx, vy, vz, wx, wy, wz) in the pelvis frame.

    ``vx, vy, vz``: the hip's velocity in the parent frame; the pelvis frame is that frame
    rotated by ``pitch`` about y, so the velocity is rotated back by it. The angular velocity
    (0, pitch rate, 0) is the same in both frames (the rotation is about that axis).
    """
    c, s = trig.cos(pitch), trig.sin(pitch)
    zero = _zero(pitch)
    return c * vx - s * vz, vy, s * vx + c * vz, zero, pitch_rate, zero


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
    ix, iy, iz, ip = columns
    pitch = position[ip]
    y, vy = (_zero(pitch), _zero(pitch)) if iy is None else (position[iy], velocity[iy])
    return (pelvis_pose(position[ix], y, position[iz], pitch, trig),
            pelvis_twist(pitch, velocity[ix], vy, velocity[iz], velocity[ip], trig))
