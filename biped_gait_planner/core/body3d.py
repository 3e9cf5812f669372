"""
The rigid bodies of the 3D robot (``urdf/biped.urdf``) and the ground reaction of a motion.

The URDF is read with the standard library (the core keeps to numpy and scipy): every link's
mass, centre of mass and inertia tensor, every joint's parent, child, origin and axis. The
forward kinematics walks the tree from the pelvis with positions, velocities and
accelerations (rotations R with R' and R''), and the reaction the ground must supply is

    F = sum m_i (a_i + g e_z),   M_O = sum c_i x m_i (a_i + g e_z) + sum R_i (I_i w_i' +
    w_i x I_i w_i),

with the body rates from R^T R' and their derivative R'^T R' + R^T R''. Its ZMP on the
plane z = h is x = (h F_x - M_y) / F_z, y = (h F_y + M_x) / F_z. A test proves it equal to
MuJoCo's inverse dynamics of the same URDF.
"""

from dataclasses import dataclass
import functools
import xml.etree.ElementTree as ElementTree

import numpy as np

from .body import shipped_urdf_path
from .dynamics import GRAVITY_M_S2
from .errors import ParameterError

URDF_NAME = 'biped.urdf'


@dataclass(frozen=True)
class Joint3D:
    """One joint: its child link, origin in the parent frame, axis (None: fixed)."""

    name: str
    parent: str
    child: str
    origin_m: np.ndarray
    axis: np.ndarray
    lower_rad: float = 0.0
    upper_rad: float = 0.0
    velocity_rad_s: float = 0.0
    effort_nm: float = 0.0


@dataclass(frozen=True)
class Robot3D:
    """The tree: links (name -> (mass, com, inertia)) and joints in an order parents first."""

    source: str
    links: dict
    joints: tuple

    @property
    def total_mass_kg(self) -> float:
        """Return the mass of the whole robot."""
        return float(sum(mass for mass, _, _ in self.links.values()))

    @property
    def joint_limits(self) -> tuple:
        """Return the revolute joints (their limits: lower, upper, velocity, effort)."""
        return tuple(j for j in self.joints if j.axis is not None)


def _floats(text, count=3):
    values = [float(v) for v in (text or ' '.join(['0'] * count)).split()]
    if len(values) != count:
        raise ValueError(f'expected {count} numbers, got {text!r}')
    return np.array(values)


def read_urdf_3d(path) -> Robot3D:
    """
    Read a URDF tree rooted at ``pelvis`` (joint origins without rotation).

    Raises
    ------
    ParameterError
        When the file cannot be read or its tree is not of that form.

    """
    try:
        root = ElementTree.parse(path).getroot()
        links = {}
        for link in root.findall('link'):
            inertial = link.find('inertial')
            if inertial is None:
                continue
            origin = inertial.find('origin')
            i = inertial.find('inertia')
            ixx, ixy, ixz, iyy, iyz, izz = (float(i.get(k, 0.0)) for k in (
                'ixx', 'ixy', 'ixz', 'iyy', 'iyz', 'izz'))
            links[link.get('name')] = (float(inertial.find('mass').get('value')),
                                       _floats(None if origin is None else origin.get('xyz')),
                                       np.array([[ixx, ixy, ixz], [ixy, iyy, iyz],
                                                 [ixz, iyz, izz]]))
        by_parent = {}
        for j in root.findall('joint'):
            origin = j.find('origin')
            if origin is not None and np.any(_floats(origin.get('rpy'))):
                raise ValueError(f"joint {j.get('name')} has a rotated origin")
            limit = j.find('limit')
            axis = None if j.get('type') == 'fixed' else _floats(j.find('axis').get('xyz'))
            joint = Joint3D(j.get('name'), j.find('parent').get('link'),
                            j.find('child').get('link'),
                            _floats(None if origin is None else origin.get('xyz')), axis,
                            *([] if limit is None else [float(limit.get(k)) for k in (
                                'lower', 'upper', 'velocity', 'effort')]))
            by_parent.setdefault(joint.parent, []).append(joint)
        order, todo = [], ['pelvis']
        while todo:
            for joint in by_parent.get(todo.pop(0), []):
                order.append(joint)
                todo.append(joint.child)
        return Robot3D(str(path), links, tuple(order))
    except (OSError, ElementTree.ParseError, AttributeError, KeyError, TypeError,
            ValueError) as exc:
        raise ParameterError('urdf', str(path), f'must be a readable URDF of the 3D biped '
                             f'({type(exc).__name__}: {exc})') from None


@functools.lru_cache(maxsize=None)
def shipped_robot_3d() -> Robot3D:
    """Return the rigid bodies of the shipped ``urdf/biped.urdf`` (read once)."""
    return read_urdf_3d(shipped_urdf_path().with_name(URDF_NAME))


def _skew(u):
    return np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])


def _rotation(axis, q):
    """Return E(q), E'(q), E''(q) (n, 3, 3) of the rotation by ``q`` about ``axis``."""
    k = _skew(axis)
    k2 = k @ k
    s, c = np.sin(q)[:, None, None], np.cos(q)[:, None, None]
    return (np.eye(3) + s * k + (1.0 - c) * k2, c * k + s * k2, -s * k + c * k2)


def frames(robot: Robot3D, base, base_pitch, joints) -> dict:
    """
    Return every link's frame: name -> (p, p', p'' (n, 3); R, R', R'' (n, 3, 3)).

    Parameters
    ----------
    robot : Robot3D
        The tree.
    base : tuple of Jet
        (x, y, z) of the pelvis origin.
    base_pitch : Jet
        The pelvis pitch about +y.
    joints : dict
        Joint name -> Jet of its angle.

    """
    p = tuple(np.column_stack([getattr(c, part) for c in base]) for part in ('v', 'd', 'dd'))
    e, e1, e2 = _rotation(np.array([0.0, 1.0, 0.0]), base_pitch.v)
    q1, q2 = base_pitch.d[:, None, None], base_pitch.dd[:, None, None]
    out = {'pelvis': p + (e, e1 * q1, e2 * q1 * q1 + e1 * q2)}
    for joint in robot.joints:
        (x, dx, ddx, r, dr, ddr) = out[joint.parent]
        o = joint.origin_m
        p = (x + r @ o, dx + dr @ o, ddx + ddr @ o)
        if joint.axis is None:
            out[joint.child] = p + (r, dr, ddr)
            continue
        q = joints[joint.name]
        e, e1, e2 = _rotation(joint.axis, q.v)
        q1, q2 = q.d[:, None, None], q.dd[:, None, None]
        de, dde = e1 * q1, e2 * q1 * q1 + e1 * q2
        out[joint.child] = p + (r @ e, dr @ e + r @ de, ddr @ e + 2.0 * dr @ de + r @ dde)
    return out


@dataclass(frozen=True)
class Wrench3D:
    """Ground reaction a motion needs: force (n, 3) and moment about the world origin (n, 3)."""

    force_n: np.ndarray
    moment_nm: np.ndarray

    def zmp(self, height_m) -> tuple:
        """Return the ZMP (x, y) on the plane z = ``height_m`` (scalar or per sample)."""
        f, m = self.force_n, self.moment_nm
        with np.errstate(divide='ignore', invalid='ignore'):
            return ((height_m * f[:, 0] - m[:, 1]) / f[:, 2],
                    (height_m * f[:, 1] + m[:, 0]) / f[:, 2])


def cross(a, b) -> np.ndarray:
    """Return the cross products of rows (n, 3) (numpy's ``cross`` costs 30 us a call)."""
    ax, ay, az = a[:, 0], a[:, 1], a[:, 2]
    bx, by, bz = b[:, 0], b[:, 1], b[:, 2]
    return np.column_stack([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx])


def point_wrench(mass_kg, position, acceleration) -> Wrench3D:
    """Return the reaction of point masses: ``m (a + g)`` and its moment (arrays (n, 3))."""
    f = mass_kg * (acceleration + np.array([0.0, 0.0, GRAVITY_M_S2]))
    return Wrench3D(f, cross(position, f))


def robot_wrench(robot: Robot3D, link_frames) -> Wrench3D:
    """Return the ground reaction the whole robot needs in the motion of ``link_frames``."""
    force = moment = 0.0
    for name, (mass, com, inertia) in robot.links.items():
        x, dx, ddx, r, dr, ddr = link_frames[name]
        c, ddc = x + r @ com, ddx + ddr @ com
        point = point_wrench(mass, c, ddc)
        rt = np.swapaxes(r, 1, 2)
        w = rt @ dr
        dw = np.swapaxes(dr, 1, 2) @ dr + rt @ ddr
        omega = np.stack([w[:, 2, 1], w[:, 0, 2], w[:, 1, 0]], axis=1)
        domega = np.stack([dw[:, 2, 1], dw[:, 0, 2], dw[:, 1, 0]], axis=1)
        spin = domega @ inertia.T + cross(omega, omega @ inertia.T)
        force = force + point.force_n
        moment = moment + point.moment_nm + np.einsum('nij,nj->ni', r, spin)
    return Wrench3D(force, moment)
