"""
The rigid bodies of the 3D robot (``urdf/biped.urdf``) and the ground reaction of a motion.

The URDF is read with the standard library (the core keeps to numpy and scipy): every link's
mass, centre of mass and inertia tensor, every joint's parent, child, origin and axis. The
forward kinematics walks the tree from the pelvis as the Newton-Euler recursion does: each
link's origin with its velocity and acceleration, its rotation R, and its angular velocity w
and acceleration w' in the world. The reaction the ground must supply is

    F = sum m_i (a_i + g e_z),   M_O = sum c_i x m_i (a_i + g e_z) + sum R_i (I_i b_i' +
    b_i x I_i b_i),

with the body rates b = R^T w and b' = R^T w'. Its ZMP on the
plane z = h is x = (h F_x - M_y) / F_z, y = (h F_y + M_x) / F_z. A test proves it equal to
MuJoCo's inverse dynamics of the same URDF.
"""

from dataclasses import dataclass
import functools
from typing import Any, cast, Iterator, Tuple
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
    axis: np.ndarray | None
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


def _unit_axis(joint):
    """Return a moving joint's axis, made unit length as URDF asks (``1 0 0`` if absent)."""
    element = joint.find('axis')
    axis = _floats('1 0 0' if element is None else element.get('xyz'))
    length = float(np.linalg.norm(axis))
    if not length > 0.0 or not np.isfinite(length):
        name = joint.get('name')
        raise ValueError(f'joint {name} has the axis {axis.tolist()} (must be a finite '
                         'non-zero vector)')
    return axis / length


def read_urdf_3d(path) -> Robot3D:
    """
    Read a URDF tree rooted at ``pelvis`` (joint origins without rotation, axes made unit).

    Raises
    ------
    ParameterError
        When the file cannot be read or its tree is not of that form.

    """
    try:
        # Any: a missing element or attribute raises below (AttributeError, TypeError)
        root: Any = ElementTree.parse(path).getroot()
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
        by_parent: dict = {}
        for j in root.findall('joint'):
            origin = j.find('origin')
            if origin is not None and np.any(_floats(origin.get('rpy'))):
                raise ValueError(f"joint {j.get('name')} has a rotated origin")
            limit = j.find('limit')
            axis = None if j.get('type') == 'fixed' else _unit_axis(j)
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


# Inside this module vectors are (3, n) and rotations (3, 3, n): a sample's components are
# rows, so the products below are a few whole-row operations. They are written out element
# by element: a matrix product (BLAS) may round differently from one process to another, and
# a plan must be the same in the node and in its planning processes, bit for bit.

def _apply(r, u) -> np.ndarray:
    """Return ``R u`` (3, n) of matrices (3, 3, n) or (3, 3) and a vector (3,) or (3, n)."""
    u = np.asarray(u)
    u = u[:, None] if u.ndim == 1 else u
    r = r[:, :, None] if r.ndim == 2 else r
    return r[:, 0] * u[0] + r[:, 1] * u[1] + r[:, 2] * u[2]


def _apply_transposed(r, u) -> np.ndarray:
    """Return ``R^T u`` (3, n) of rotations (3, 3, n) and vectors (3, n)."""
    return r[0] * u[0] + r[1] * u[1] + r[2] * u[2]


def _cross(a, b) -> np.ndarray:
    """Return the cross products of columns (3, n)."""
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def _rotate(r, axis, q) -> np.ndarray:
    """Return ``R E(q)``, E the rotation by ``q`` (n,) about the unit ``axis``."""
    s, c = np.sin(q), np.cos(q)
    k: Any = np.flatnonzero(axis)
    if len(k) == 1:   # a coordinate axis +-e_k: E mixes the two other columns only
        k = int(k[0])
        s = s * axis[k]
        i, j = (k + 1) % 3, (k + 2) % 3
        out = np.empty(np.shape(r))
        out[:, k] = r[:, k]
        out[:, i] = c * r[:, i] + s * r[:, j]
        out[:, j] = c * r[:, j] - s * r[:, i]
        return out
    skew = _skew(axis)   # Rodrigues: E = 1 + sin q K + (1 - cos q) K^2
    e = np.eye(3)[:, :, None] + s * skew[:, :, None] + (1.0 - c) * (skew @ skew)[:, :, None]
    return np.stack([_apply(r, e[:, j]) for j in range(3)], axis=1)


@dataclass(frozen=True)
class Frame:
    """A link frame's motion (world): origin p, p', p'' and w, w' (3, n); rotation (3, 3, n)."""

    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    r: np.ndarray
    w: np.ndarray
    dw: np.ndarray

    def point(self, offset) -> tuple:
        """Return the position and acceleration (3, n) of the link's point at ``offset``."""
        arm = _apply(self.r, offset)
        return (self.p + arm,
                self.a + _cross(self.dw, arm) + _cross(self.w, _cross(self.w, arm)))


def frames(robot: Robot3D, base, base_pitch, joints, base_yaw=None) -> dict:
    """
    Return every link's :class:`Frame`, name -> frame (the Newton-Euler forward recursion).

    A child turning by q about its joint's axis u (world: R_parent u) has
    w = w_parent + q' u and w' = w'_parent + q'' u + q' w_parent x u; its origin moves with
    the parent's point at the joint's origin.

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
    base_yaw : Jet, optional
        The pelvis heading about +z, turned before the pitch (None: 0).

    """
    y = np.array([0.0, 1.0, 0.0])[:, None]
    p = cast(Tuple[np.ndarray, np.ndarray, np.ndarray],
             tuple(np.stack([getattr(c, part) for c in base]) for part in ('v', 'd', 'dd')))
    n = p[0].shape[1]
    r = np.broadcast_to(np.eye(3)[:, :, None], (3, 3, n))
    if base_yaw is None:
        w, dw = base_pitch.d * y, base_pitch.dd * y
    else:   # R = Rz(yaw) Ry(pitch): the pitch axis is y turned by the yaw
        z = np.array([0.0, 0.0, 1.0])[:, None]
        r = _rotate(r, z[:, 0], base_yaw.v)
        axis = r[:, 1]
        w = base_yaw.d * z + base_pitch.d * axis
        spin = _cross(base_yaw.d * z, axis)   # the pitch axis turning with the yaw
        dw = base_yaw.dd * z + base_pitch.dd * axis + base_pitch.d * spin
    r = _rotate(r, y[:, 0], base_pitch.v)
    out = {'pelvis': Frame(*p, r, w, dw)}
    for joint in robot.joints:
        parent = out[joint.parent]
        arm = _apply(parent.r, joint.origin_m)
        w_arm = _cross(parent.w, arm)
        p = (parent.p + arm, parent.v + w_arm,
             parent.a + _cross(parent.dw, arm) + _cross(parent.w, w_arm))
        if joint.axis is None:
            out[joint.child] = Frame(*p, parent.r, parent.w, parent.dw)
            continue
        q = joints[joint.name]
        u = _apply(parent.r, joint.axis)
        out[joint.child] = Frame(*p, _rotate(parent.r, joint.axis, q.v), parent.w + q.d * u,
                                 parent.dw + q.dd * u + q.d * _cross(parent.w, u))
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
    return _cross(a.T, b.T).T


def point_wrench(mass_kg, position, acceleration) -> Wrench3D:
    """Return the reaction of point masses: ``m (a + g)`` and its moment (arrays (n, 3))."""
    f = mass_kg * (acceleration + np.array([0.0, 0.0, GRAVITY_M_S2]))
    return Wrench3D(f, cross(position, f))


def link_wrenches(robot: Robot3D, link_frames) -> Iterator[tuple]:
    """
    Yield each link's name and the reaction its motion and weight need (each (3, n)).

    The force ``f = m (c'' + g e_z)`` at the centre of mass c, its moment ``c x f`` about the
    world origin and the spin ``R (I b' + b x I b)``, the links in the URDF's order (two
    moments: :func:`robot_wrench` adds them in the order it always has, bit for bit).
    """
    g = np.array([0.0, 0.0, GRAVITY_M_S2])[:, None]
    for name, (mass, com, inertia) in robot.links.items():
        frame = link_frames[name]
        c, ddc = frame.point(com)
        f = mass * (ddc + g)
        # I b' + b x I b in the body frame (b = R^T w), turned back to the world.
        w = _apply_transposed(frame.r, frame.w)
        spin = _apply(inertia, _apply_transposed(frame.r, frame.dw)) + _cross(
            w, _apply(inertia, w))
        yield name, f, _cross(c, f), _apply(frame.r, spin)


def robot_wrench(robot: Robot3D, link_frames) -> Wrench3D:
    """Return the ground reaction the whole robot needs in the motion of ``link_frames``."""
    force = moment = 0.0
    for _, f, arm, spin in link_wrenches(robot, link_frames):
        force = force + f
        moment = moment + arm + spin
    return Wrench3D(cast(np.ndarray, force).T, cast(np.ndarray, moment).T)


def joint_torques(robot: Robot3D, link_frames, ground) -> dict:
    """
    Return each moving joint's torque (n,) for the motion, given the ground's wrench on links.

    The backward pass of the Newton-Euler recursion: a joint's parent must supply what the
    subtree below the joint needs (:func:`link_wrenches`, summed) less what the ground gives
    it; the torque is the joint axis u (world) . (M_sub - p_joint x F_sub), the moment about
    the joint's origin p_joint. ``ground`` maps a link name to the (force, moment about the
    origin) (3, n) the ground exerts on it (the feet); the sign is that of MuJoCo's
    generalised forces (the parent turns the child about +u).
    """
    sub = {}
    for name, f, arm, spin in link_wrenches(robot, link_frames):
        sub[name] = (f, arm + spin)
    for name, (f, m) in ground.items():
        own = sub.get(name, (0.0, 0.0))
        sub[name] = (own[0] - f, own[1] - m)
    torques = {}
    for joint in reversed(robot.joints):
        if joint.child not in sub:
            continue
        f, m = sub[joint.child]
        if joint.axis is not None:
            frame = link_frames[joint.child]
            moment = m - _cross(frame.p, f)
            u = _apply(frame.r, joint.axis)
            torques[joint.name] = u[0] * moment[0] + u[1] * moment[1] + u[2] * moment[2]
        parent = sub.get(joint.parent, (0.0, 0.0))
        sub[joint.parent] = (parent[0] + f, parent[1] + m)
    return torques
