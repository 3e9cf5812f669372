"""
Planar two-link legs with a hinged foot: inverse and forward kinematics (SPEC 9).

With hip pitch ``a`` and ``b = a + knee``: knee = hip + L_thigh (-sin a, -cos a),
ankle = knee + L_shank (-sin b, -cos b), foot pitch = hip + knee + ankle pitch (trunk upright).
The knee bends forward (knee pitch >= 0).
"""

from dataclasses import dataclass

import numpy as np

JOINT_NAMES = ('left_hip_pitch', 'left_knee_pitch', 'left_ankle_pitch',
               'right_hip_pitch', 'right_knee_pitch', 'right_ankle_pitch')


@dataclass(frozen=True)
class LegState:
    """Joint angles of one leg with their first and second time derivatives (arrays)."""

    hip: tuple
    knee: tuple
    ankle: tuple


def reach(hip_x, hip_z, ankle_x, ankle_z):
    """Return the hip-to-ankle distance."""
    return np.hypot(np.asarray(ankle_x) - hip_x, np.asarray(ankle_z) - hip_z)


def leg_ik_derivatives(hip_x, hip_z, ankle_x, ankle_z, foot_pitch, thigh_m, shank_m):
    """
    Inverse kinematics with velocities and accelerations.

    Each pose argument is a tuple (position, velocity, acceleration) of arrays. The joint rates
    solve ``J qdot = d'`` and ``J qddot = d'' - Jdot qdot`` for the hip-to-ankle vector d.
    """
    dx = [np.asarray(ankle_x[i]) - np.asarray(hip_x[i]) for i in range(3)]
    dz = [np.asarray(ankle_z[i]) - np.asarray(hip_z[i]) for i in range(3)]
    l1, l2 = thigh_m, shank_m
    r2 = dx[0] ** 2 + dz[0] ** 2
    cos_k = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    with np.errstate(invalid='ignore'):
        knee = np.arccos(np.where(np.abs(cos_k) <= 1.0, cos_k, np.nan))
    phi = np.arctan2(-dx[0], -dz[0])
    a = phi - np.arctan2(l2 * np.sin(knee), l1 + l2 * np.cos(knee))
    b = a + knee
    sa, ca, sb, cb = np.sin(a), np.cos(a), np.sin(b), np.cos(b)
    # J = [[-l1 ca, -l2 cb], [l1 sa, l2 sb]], det = -l1 l2 sin(knee)
    det = l1 * l2 * (sa * cb - ca * sb)
    with np.errstate(divide='ignore', invalid='ignore'):
        da = (l2 * sb * dx[1] + l2 * cb * dz[1]) / det
        db = (-l1 * sa * dx[1] - l1 * ca * dz[1]) / det
        rx = dx[2] - (l1 * sa * da * da + l2 * sb * db * db)
        rz = dz[2] - (l1 * ca * da * da + l2 * cb * db * db)
        dda = (l2 * sb * rx + l2 * cb * rz) / det
        ddb = (-l1 * sa * rx - l1 * ca * rz) / det
    p = foot_pitch
    return LegState(hip=(a, da, dda), knee=(knee, db - da, ddb - dda),
                    ankle=(p[0] - b, p[1] - db, p[2] - ddb))


def leg_fk(hip_pitch, knee_pitch, ankle_pitch, hip_x, hip_z, thigh_m, shank_m):
    """Return knee (x, z), ankle (x, z) and foot pitch from the joint angles."""
    a = np.asarray(hip_pitch)
    b = a + knee_pitch
    knee = (hip_x - thigh_m * np.sin(a), hip_z - thigh_m * np.cos(a))
    ankle = (knee[0] - shank_m * np.sin(b), knee[1] - shank_m * np.cos(b))
    return knee, ankle, b + ankle_pitch
