"""
Exact planar rigid-body dynamics of the robot: the ground reaction a motion needs, its ZMP.

For bodies of mass m_i, centre of mass (x_i, z_i) and pitch inertia I_i, the ground must
supply the force F = sum m_i (x_i'', z_i'' + g) and, about the world origin, the moment
M = sum m_i (z_i x_i'' - x_i (z_i'' + g)) + sum I_i theta_i'' (about +y). The ZMP is the
point of the support line where that reaction has no moment: on a horizontal plane z = h,
x = (h F_x - M) / F_z, the point-mass formula x_h - z_h x_h'' / (z_h'' + g) when one mass
at the hip is all there is.
"""

from dataclasses import dataclass
from typing import cast

import numpy as np

GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True)
class Wrench:
    """Ground reaction a motion needs: force (x, z) and moment about the world origin (y)."""

    force_x_n: np.ndarray
    force_z_n: np.ndarray
    moment_y_nm: np.ndarray

    def __add__(self, other: 'Wrench') -> 'Wrench':
        """Return the sum of two reactions (bodies moved together)."""
        return Wrench(self.force_x_n + other.force_x_n, self.force_z_n + other.force_z_n,
                      self.moment_y_nm + other.moment_y_nm)


def body_wrench(mass_kg, x, z, ddx, ddz, inertia_kg_m2=0.0, ddtheta=0.0) -> Wrench:
    """Return the reaction one body needs: ``m (a - g)`` and its moment about the origin."""
    fx = mass_kg * ddx
    fz = mass_kg * (ddz + GRAVITY_M_S2)
    return Wrench(fx, fz, z * fx - x * fz + inertia_kg_m2 * ddtheta)


def _frame_points(origin, angle, offsets):
    """
    Return position and acceleration of points fixed in a rotating link frame.

    ``origin`` is ((x, z), (x'', z'')) of the frame, ``angle`` (theta, theta', theta'') its
    pitch about +y; a frame offset (c_x, c_z) is at R(theta) c, R(theta) c = (c_x cos + c_z
    sin, -c_x sin + c_z cos), whose acceleration is theta'' R'(theta) c - theta'^2 R(theta) c.
    """
    (x0, z0), (ax0, az0) = origin
    th, dth, ddth = angle
    c, s = np.cos(th), np.sin(th)
    w2 = dth * dth
    out = []
    for offset_x, offset_z in offsets:
        rx, rz = offset_x * c + offset_z * s, -offset_x * s + offset_z * c
        tx, tz = -offset_x * s + offset_z * c, -offset_x * c - offset_z * s
        out.append(((x0 + rx, z0 + rz), (ax0 + ddth * tx - w2 * rx, az0 + ddth * tz - w2 * rz)))
    return out


def multibody_wrench(body, hip, hip_pitch, leg_states) -> Wrench:
    """
    Return the ground reaction the whole robot needs (trunk and both legs).

    Parameters
    ----------
    body : BodyModel
        Masses, centres of mass and inertias (from the URDF).
    hip : tuple
        ((x, z), (x'', z'')) of the hip point (the pelvis frame), arrays.
    hip_pitch : tuple
        (pitch, pitch', pitch'') of the trunk.
    leg_states : sequence of LegState
        Joint angles with rates and accelerations of the left and right leg.

    """
    trunk, thigh, shank, foot = body.links
    ((com, acc),) = _frame_points(hip, hip_pitch, [(trunk.com_x_m, trunk.com_z_m)])
    total = body_wrench(trunk.mass_kg, com[0], com[1], acc[0], acc[1],
                        trunk.inertia_yy_kg_m2, hip_pitch[2])
    for state in leg_states:
        angle = tuple(hip_pitch[i] + state.hip[i] for i in range(3))
        origin = hip
        for link, joint, length in ((thigh, state.knee, body.thigh_m),
                                    (shank, state.ankle, body.shank_m), (foot, None, None)):
            points = [(link.com_x_m, link.com_z_m)] + ([] if joint is None else
                                                       [(0.0, -cast(float, length))])
            (com, acc), *end = _frame_points(origin, angle, points)
            total = total + body_wrench(link.mass_kg, com[0], com[1], acc[0], acc[1],
                                        link.inertia_yy_kg_m2, angle[2])
            if joint is not None:
                origin = end[0]
                angle = tuple(angle[i] + joint[i] for i in range(3))
    return total


def zmp_on_line(wrench: Wrench, point_x, point_z, slope=0.0):
    """
    Return the x of the ZMP on the support line through (point_x, point_z) with ``slope``.

    The ground line z = point_z + slope (x - point_x); the reaction's line of action meets it
    where P_z F_x - P_x F_z = M.
    """
    fx, fz, m = wrench.force_x_n, wrench.force_z_n, wrench.moment_y_nm
    return (m - (point_z - slope * point_x) * fx) / (slope * fx - fz)
