"""
Legs of six joints (SPEC 16, ``walk.lateral``): analytic inverse kinematics in 3D.

Each leg of ``urdf/biped.urdf`` is, from the pelvis: hip yaw (about z), hip roll (x) and hip
pitch (y), whose axes meet at the hip joint, y = +-hip_width / 2 from the hip point; knee
pitch; ankle pitch and ankle roll (x), whose axes meet at the ankle. The foot's orientation
is

    R_foot = Rz(yaw) Rx(hip roll) Ry(hip pitch + knee + ankle pitch) Rx(ankle roll),

and the inverse kinematics holds it at ``Rz(heading) Ry(foot pitch)``: the sole's lateral
axis horizontal, its forward axis at the foothold's heading with the planned pitch. Six
joints hold all six coordinates of the foot, so no foot turns on the ground (with five, a
foot pitched by theta on a leg rolled by r turned about z by atan(sin r tan theta)).

The closed form is Kajita's (Introduction to Humanoid Robotics, 2.5): from the ankle, the
hip joint seen in the foot's frame, ``r = R_foot^T (hip joint - ankle)``, gives the knee
(the law of cosines), the ankle roll ``atan2(r_y, r_z)`` and the ankle pitch; the hip's
rotation ``Rz(yaw) Rx(roll) Ry(pitch) = R_foot Rx(-ankle roll) Ry(-(knee + ankle pitch))``
gives the hip's three angles, with R_foot seen from the pelvis (its heading less the
pelvis's). The trunk is upright, turned by the pelvis heading ``hip_yaw``.

Everything is computed on second-order jets (:mod:`.jet`; here in compiled loops,
:func:`~.kernels.leg_ik`), so the joint rates and accelerations are the exact time
derivatives of the angles (the chain rule).
"""

from dataclasses import dataclass

import numpy as np

from . import kernels
from .jet import Jet
from .params import GaitParams

FEET = ('left', 'right')
KINDS = ('hip_yaw', 'hip_roll', 'hip_pitch', 'knee_pitch', 'ankle_pitch', 'ankle_roll')
#: The twelve joints of the 3D robot: per leg (left, right) in chain order from the pelvis.
JOINT_NAMES_3D = tuple(f'{side}_{kind}' for side in FEET for kind in KINDS)


@dataclass(frozen=True)
class Leg3D:
    """The six joint angles of one leg as jets, in chain order (:data:`KINDS`)."""

    hip_yaw: Jet
    hip_roll: Jet
    hip_pitch: Jet
    knee_pitch: Jet
    ankle_pitch: Jet
    ankle_roll: Jet

    def joints(self) -> tuple:
        """Return the six jets in chain order."""
        return tuple(getattr(self, kind) for kind in KINDS)


def hip_joint_offset(side: int, hip_width_m: float) -> float:
    """Return the y of a leg's hip joint from the hip point: +w/2 left (0), -w/2 right (1)."""
    return (0.5 if side == 0 else -0.5) * hip_width_m


def leg_ik_3d(hip: tuple, ankle: tuple, foot_pitch: Jet, heading: Jet, side: int,
              hip_width_m: float, thigh_m: float, shank_m: float,
              pelvis_yaw: Jet | None = None) -> Leg3D:
    """
    Return the six joint angles of one leg with their rates and accelerations.

    Parameters
    ----------
    hip : tuple of Jet
        (x, y, z) of the hip point (the pelvis origin; the trunk upright, heading 0).
    ankle : tuple of Jet
        (x, y, z) of the ankle.
    foot_pitch : Jet
        The foot's pitch (positive: toe down).
    heading : Jet
        The foot's yaw (its foothold's heading; positive: turned to the left).
    side : int
        0 for the left leg, 1 for the right.
    hip_width_m, thigh_m, shank_m : float
        Distance between the hip joints, hip to knee, knee to ankle.
    pelvis_yaw : Jet, optional
        The pelvis heading (``hip_yaw``; None: 0). The hip joints turn with it, and the hip
        yaw joint turns the foot by the heading less the pelvis's.

    Returns
    -------
    Leg3D
        NaN where the ankle is out of reach.

    """
    n = np.shape(hip[0].v)[-1]

    def rows(u: Jet) -> np.ndarray:   # (n, 3): value, rate, acceleration
        return np.array(u.triple(), float).reshape(3, n).T

    def xyz(point: tuple) -> np.ndarray:
        return np.ascontiguousarray(np.stack([rows(c) for c in point], axis=1))

    yaw = rows(pelvis_yaw) if pelvis_yaw is not None else np.zeros((n, 3))
    out = kernels.leg_ik(xyz(hip), xyz(ankle), np.ascontiguousarray(rows(foot_pitch)),
                         np.ascontiguousarray(rows(heading)), np.ascontiguousarray(yaw),
                         pelvis_yaw is not None, hip_joint_offset(side, hip_width_m),
                         float(thigh_m), float(shank_m))
    return Leg3D(*(Jet(out[:, k, 0], out[:, k, 1], out[:, k, 2]) for k in range(6)))


def legs_3d(params: GaitParams, pos: np.ndarray, vel: np.ndarray, acc: np.ndarray,
            columns: dict) -> list:
    """
    Return the :class:`Leg3D` of the left and right leg for Cartesian samples.

    ``pos``, ``vel``, ``acc`` are (n, m) samples whose columns ``columns`` maps from the
    channel names (``hip_x``, ``left_ankle_y``, ...). A foot's heading is its channel
    ``<side>_foot_yaw`` where the samples have one, else 0, and the pelvis's ``hip_yaw``
    (the legs of samples whose pelvis faces +x throughout are computed as before it).
    """
    def channel(name):
        i = columns[name]
        return Jet(pos[:, i], vel[:, i], acc[:, i])

    hip = tuple(channel(f'hip_{axis}') for axis in 'xyz')
    turning = 'hip_yaw' in columns and bool(np.any(pos[:, columns['hip_yaw']]))

    def heading(side):
        name = f'{side}_foot_yaw'
        return channel(name) if name in columns else Jet.constant(0.0, hip[0])

    leg = params.leg
    return [leg_ik_3d(hip, tuple(channel(f'{side}_ankle_{axis}') for axis in 'xyz'),
                      channel(f'{side}_foot_pitch'), heading(side), s,
                      leg.hip_width_m, leg.thigh_length_m, leg.shank_length_m,
                      channel('hip_yaw') if turning else None)
            for s, side in enumerate(FEET)]


def joint_arrays(legs: list) -> tuple:
    """Return (position, velocity, acceleration), each (n, 12) in JOINT_NAMES_3D order."""
    columns = [j for leg in legs for j in leg.joints()]
    return tuple(np.column_stack([getattr(j, part) for j in columns]) for part in ('v', 'd', 'dd'))
