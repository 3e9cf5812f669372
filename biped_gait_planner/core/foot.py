"""
Foot geometry in the sagittal plane: ankle pose, sole points, rotation about a contact point.

Pitch is positive toe down (REP 103, rotation about +y); a point (x, z) rotated about +y by
angle d becomes (x cos d + z sin d, -x sin d + z cos d).
"""

from dataclasses import dataclass
from typing import Tuple

import numpy as np


@dataclass(frozen=True)
class FootGeometry:
    """Ankle-to-sole geometry of the foot (``foot.*`` parameters)."""

    ankle_height_m: float
    heel_length_m: float
    toe_length_m: float

    def sole_point(self, x_a, z_a, pitch, along_m):
        """Return (x, z) of the sole point ``along_m`` ahead of the ankle (heel: negative)."""
        c, s = np.cos(pitch), np.sin(pitch)
        return (x_a + along_m * c - self.ankle_height_m * s,
                z_a - along_m * s - self.ankle_height_m * c)

    def toe(self, x_a, z_a, pitch):
        """Return the toe point (SPEC 3 erratum 1)."""
        return self.sole_point(x_a, z_a, pitch, self.toe_length_m)

    def heel(self, x_a, z_a, pitch):
        """Return the heel point (SPEC 3 erratum 1)."""
        return self.sole_point(x_a, z_a, pitch, -self.heel_length_m)

    def flat_ankle(self, x_ground: float, h_ground: float, slope: float) -> Tuple[float, float]:
        """
        Return the ankle (x, z) of a foot resting flat on the ground.

        The sole point under the ankle is at ``(x_ground, h_ground)``, the ground's slope is
        ``slope`` (the foot pitch).
        """
        return (x_ground + self.ankle_height_m * np.sin(slope),
                h_ground + self.ankle_height_m * np.cos(slope))


def rotate(point, center, angle):
    """Rotate ``point`` about ``center`` by ``angle`` about +y."""
    rx, rz = point[0] - center[0], point[1] - center[1]
    c, s = np.cos(angle), np.sin(angle)
    return (center[0] + rx * c + rz * s, center[1] - rx * s + rz * c)


@dataclass(frozen=True)
class Pivot:
    """
    The ankle rotating rigidly about a fixed contact point while the pitch changes.

    ``ankle(t) = rotate(ankle_ref, center, pitch(t) - pitch_ref)``.
    """

    center_x_m: float
    center_z_m: float
    ankle_ref_x_m: float
    ankle_ref_z_m: float
    pitch_ref_rad: float

    def state(self, p, dp, ddp):
        """Return ankle x and z, each as (position, velocity, acceleration), from the pitch's."""
        return pivot_state(np.asarray(p, float), np.asarray(dp, float), np.asarray(ddp, float),
                           self.center_x_m, self.center_z_m, self.ankle_ref_x_m - self.center_x_m,
                           self.ankle_ref_z_m - self.center_z_m, self.pitch_ref_rad)


def pivot_state(p, dp, ddp, cx, cz, rx, rz, p_ref):
    """
    Vectorised ankle kinematics of a pivoting foot (arrays broadcast together).

    The arm ``w = R(p - p_ref) r`` turns with the pitch: velocity ``dp (w_z, -w_x)``,
    acceleration ``ddp (w_z, -w_x) - dp^2 (w_x, w_z)``.
    """
    d = p - p_ref
    c, s = np.cos(d), np.sin(d)
    wx = rx * c + rz * s
    wz = -rx * s + rz * c
    x = (cx + wx, dp * wz, ddp * wz - dp * dp * wx)
    z = (cz + wz, -dp * wx, -ddp * wx - dp * dp * wz)
    return x, z
