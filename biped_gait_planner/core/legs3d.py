"""
Legs of five joints (issue 15, ``walk.lateral``): analytic inverse kinematics in 3D.

Each leg of ``urdf/biped.urdf`` is, from the pelvis: hip roll (about x) and hip pitch (y) at
the hip joint, y = +-hip_width / 2 from the hip point; knee pitch; ankle pitch and ankle roll
(x) at the ankle. With the trunk upright, the ankle at d = (dx, dy, dz) from the hip joint:

- the hip roll ``r = atan2(dy, -dz)`` turns the leg's plane to hold the ankle; in that plane
  the ankle is at (dx, -h), h = sqrt(dy^2 + dz^2), and hip pitch and knee are the sagittal
  IK's (:mod:`.legs`);
- the foot's orientation is Rx(r) Ry(theta) Rx(ankle_roll), theta = hip + knee + ankle
  pitch. The sole is parallel to the ground when its lateral axis is horizontal (the heel
  and toe edges lie on the ground) and its forward axis has the planned foot pitch p:
  ``sin theta = sin p / cos r`` and ``tan(ankle_roll) = -tan r / cos theta``. On a flat foot
  (p = 0) that is theta = 0, ankle_roll = -r: the sole exactly flat; a pitched foot turns
  about z by atan(sin r tan theta) (5 joints hold 5 of its 6 coordinates).

Everything is computed on :class:`~.jet.Jet` s, so the joint rates and accelerations are the
exact time derivatives of the angles (the chain rule).
"""

from dataclasses import dataclass

import numpy as np

from . import jet
from .jet import Jet

FEET = ('left', 'right')
KINDS = ('hip_roll', 'hip_pitch', 'knee_pitch', 'ankle_pitch', 'ankle_roll')
#: The ten joints of the 3D robot: per leg (left, right) in chain order from the pelvis.
JOINT_NAMES_3D = tuple(f'{side}_{kind}' for side in FEET for kind in KINDS)


@dataclass(frozen=True)
class Leg3D:
    """The five joint angles of one leg as jets, in chain order (:data:`KINDS`)."""

    hip_roll: Jet
    hip_pitch: Jet
    knee_pitch: Jet
    ankle_pitch: Jet
    ankle_roll: Jet

    def joints(self) -> tuple:
        """Return the five jets in chain order."""
        return (self.hip_roll, self.hip_pitch, self.knee_pitch, self.ankle_pitch,
                self.ankle_roll)


def hip_joint_offset(side: int, hip_width_m: float) -> float:
    """Return the y of a leg's hip joint from the hip point: +w/2 left (0), -w/2 right (1)."""
    return (0.5 if side == 0 else -0.5) * hip_width_m


def leg_ik_3d(hip, ankle, foot_pitch, side, hip_width_m, thigh_m, shank_m) -> Leg3D:
    """
    Return the five joint angles of one leg with their rates and accelerations.

    Parameters
    ----------
    hip : tuple of Jet
        (x, y, z) of the hip point (the pelvis origin; the trunk upright).
    ankle : tuple of Jet
        (x, y, z) of the ankle.
    foot_pitch : Jet
        The foot's pitch (positive: toe down).
    side : int
        0 for the left leg, 1 for the right.
    hip_width_m, thigh_m, shank_m : float
        Distance between the hip joints, hip to knee, knee to ankle.

    Returns
    -------
    Leg3D
        NaN where the ankle is out of reach.

    """
    dx = ankle[0] - hip[0]
    dy = ankle[1] - (hip[1] + hip_joint_offset(side, hip_width_m))
    dz = ankle[2] - hip[2]
    roll = jet.arctan2(dy, -dz)
    h2 = dy * dy + dz * dz
    h = jet.sqrt(h2)
    l1, l2 = thigh_m, shank_m
    knee = jet.arccos((dx * dx + h2 - (l1 * l1 + l2 * l2)) / (2.0 * l1 * l2))
    phi = jet.arctan2(-dx, h)
    hip_pitch = phi - jet.arctan2(l2 * jet.sin(knee), l1 + l2 * jet.cos(knee))
    theta = jet.arcsin(jet.sin(foot_pitch) / jet.cos(roll))
    ankle_pitch = theta - hip_pitch - knee
    ankle_roll = -jet.arctan2(jet.sin(roll), jet.cos(roll) * jet.cos(theta))
    return Leg3D(roll, hip_pitch, knee, ankle_pitch, ankle_roll)


def legs_3d(params, pos, vel, acc, columns) -> list:
    """
    Return the :class:`Leg3D` of the left and right leg for Cartesian samples.

    ``pos``, ``vel``, ``acc`` are (n, m) samples whose columns ``columns`` maps from the
    channel names (``hip_x``, ``left_ankle_y``, ...).
    """
    def channel(name):
        i = columns[name]
        return Jet(pos[:, i], vel[:, i], acc[:, i])

    hip = tuple(channel(f'hip_{axis}') for axis in 'xyz')
    leg = params.leg
    return [leg_ik_3d(hip, tuple(channel(f'{side}_ankle_{axis}') for axis in 'xyz'),
                      channel(f'{side}_foot_pitch'), s, leg.hip_width_m, leg.thigh_length_m,
                      leg.shank_length_m) for s, side in enumerate(FEET)]


def joint_arrays(legs) -> tuple:
    """Return (position, velocity, acceleration), each (n, 10) in JOINT_NAMES_3D order."""
    columns = [j for leg in legs for j in leg.joints()]
    return tuple(np.column_stack([getattr(j, part) for j in columns]) for part in ('v', 'd', 'dd'))
