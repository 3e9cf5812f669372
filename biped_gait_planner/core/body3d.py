"""
The rigid bodies of the 3D robot (``urdf/biped.urdf``) and the ground reaction of a motion.

The URDF is read with the standard library (the core keeps to numpy, scipy, numba): every link's
mass, centre of mass and inertia tensor, every joint's parent, child, origin and axis. The
forward kinematics walks the tree from the pelvis as the Newton-Euler recursion does: each
link's origin with its velocity and acceleration, its rotation R, and its angular velocity w
and acceleration w' in the world. The reaction the ground must supply is

    F = sum m_i (a_i + g e_z),   M_O = sum c_i x m_i (a_i + g e_z) + sum R_i (I_i b_i' +
    b_i x I_i b_i),

with the body rates b = R^T w and b' = R^T w'. Its ZMP on the
plane z = h is x = (h F_x - M_y) / F_z, y = (h F_y + M_x) / F_z. A test proves it equal to
MuJoCo's inverse dynamics of the same URDF. The recursions run in :mod:`.kernels` (compiled
loops over the samples); this module marshals the tree and the motion for them.
"""

from dataclasses import dataclass
import functools
from typing import Any, Tuple
import xml.etree.ElementTree as ElementTree

import numpy as np

from . import kernels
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

    @functools.cached_property
    def arrays(self) -> 'TreeArrays':
        """Return the tree as the compiled loops take it (:func:`tree_arrays`, made once)."""
        return tree_arrays(self)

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


def _cross(a, b) -> np.ndarray:
    """Return the cross products of columns (3, n), written out element by element."""
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


@dataclass(frozen=True)
class Frame:
    """A link frame's motion (world): origin p, p', p'' and w, w' (3, n); rotation (3, 3, n)."""

    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    r: np.ndarray
    w: np.ndarray
    dw: np.ndarray


@dataclass(frozen=True)
class LinkFrames:
    """Every link's motion (:func:`frames`): arrays (n, links, 3) and (n, links, 3, 3)."""

    index: dict
    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    r: np.ndarray
    w: np.ndarray
    dw: np.ndarray

    def __getitem__(self, name: str) -> Frame:
        """Return the :class:`Frame` of the link ``name`` (views of the arrays)."""
        i = self.index[name]
        return Frame(self.p[:, i].T, self.v[:, i].T, self.a[:, i].T,
                     self.r[:, i].transpose(1, 2, 0), self.w[:, i].T, self.dw[:, i].T)


@dataclass(frozen=True)
class TreeArrays:
    """A :class:`Robot3D` as the compiled loops of :mod:`.kernels` take it."""

    index: dict
    parent: np.ndarray
    origin: np.ndarray
    k_axis: np.ndarray
    axis: np.ndarray
    skew: np.ndarray
    skew2: np.ndarray
    massive: tuple
    mass_index: np.ndarray
    mass: np.ndarray
    com: np.ndarray
    inertia: np.ndarray


def _axis_kind(axis) -> int:
    """Return k for a coordinate axis +-e_k, -1 for another axis, -2 for none (fixed)."""
    if axis is None:
        return -2
    nonzero = np.flatnonzero(axis)
    return int(nonzero[0]) if len(nonzero) == 1 else -1


def tree_arrays(robot: Robot3D) -> TreeArrays:
    """Return the arrays of ``robot``'s tree: link 0 the pelvis, link j + 1 joint j's child."""
    index = {'pelvis': 0}
    for j, joint in enumerate(robot.joints):
        index[joint.child] = j + 1
    axes = [np.zeros(3) if j.axis is None else np.asarray(j.axis, float) for j in robot.joints]
    skews = [_skew(u) for u in axes]
    massive = tuple(robot.links)
    return TreeArrays(
        index, np.array([index[j.parent] for j in robot.joints], dtype=np.int64),
        np.array([j.origin_m for j in robot.joints], float).reshape(-1, 3),
        np.array([_axis_kind(j.axis) for j in robot.joints], dtype=np.int64),
        np.array(axes).reshape(-1, 3), np.array(skews).reshape(-1, 3, 3),
        np.array([k @ k for k in skews]).reshape(-1, 3, 3), massive,
        np.array([index[name] for name in massive], dtype=np.int64),
        np.array([robot.links[name][0] for name in massive], float),
        np.array([robot.links[name][1] for name in massive], float).reshape(-1, 3),
        np.array([robot.links[name][2] for name in massive], float).reshape(-1, 3, 3))


_Array = np.ndarray
#: The arguments of the kernels' forward recursion (:meth:`Motion.args`).
_ForwardArgs = Tuple[_Array, _Array, _Array, _Array, _Array, _Array, _Array, _Array, _Array,
                     bool, _Array]


@dataclass(frozen=True)
class Motion:
    """
    A motion of a tree as the compiled loops take it (:func:`motion`), sample first.

    ``base`` (n, 3, 3): the pelvis origin's position, velocity and acceleration (each x, y,
    z); ``pitch`` and ``yaw`` (n, 3): the pelvis angles' jets (``turning``: the yaw is used);
    ``q`` (n, joints, 3): each joint's jet in :attr:`Robot3D.joints` order (0 if fixed).
    """

    base: np.ndarray
    pitch: np.ndarray
    yaw: np.ndarray
    turning: bool
    q: np.ndarray

    def args(self, tree: TreeArrays) -> '_ForwardArgs':
        """Return the arguments of the kernels' forward recursion for ``tree``."""
        return (tree.parent, tree.origin, tree.k_axis, tree.axis, tree.skew, tree.skew2,
                self.base, self.pitch, self.yaw, self.turning, self.q)


def motion(robot: Robot3D, base, base_pitch, joints, base_yaw=None) -> Motion:
    """
    Return the :class:`Motion` of the pelvis and joint jets.

    Parameters
    ----------
    robot : Robot3D
        The tree.
    base : tuple of Jet
        (x, y, z) of the pelvis origin.
    base_pitch : Jet
        The pelvis pitch about +y.
    joints : dict
        Joint name -> Jet of its angle (every moving joint of ``robot``).
    base_yaw : Jet, optional
        The pelvis heading about +z, turned before the pitch (None: 0).

    """
    n = np.shape(base[0].v)[-1]

    def rows(jet) -> np.ndarray:   # (n, 3): value, rate, acceleration
        return np.array(jet.triple(), float).reshape(3, n).T

    pitch = np.ascontiguousarray(rows(base_pitch))
    q = np.zeros((n, len(robot.joints), 3))
    for j, joint in enumerate(robot.joints):
        if joint.axis is not None:
            q[:, j] = rows(joints[joint.name])
    return Motion(np.ascontiguousarray(np.stack([rows(c) for c in base], axis=2)), pitch,
                  pitch if base_yaw is None else np.ascontiguousarray(rows(base_yaw)),
                  base_yaw is not None, q)


def frames(robot: Robot3D, base, base_pitch, joints, base_yaw=None) -> LinkFrames:
    """
    Return every link's motion (the Newton-Euler forward recursion, :mod:`.kernels`).

    A child turning by q about its joint's axis u (world: R_parent u) has
    w = w_parent + q' u and w' = w'_parent + q'' u + q' w_parent x u; its origin moves with
    the parent's point at the joint's origin. The pelvis turns by R = Rz(yaw) Ry(pitch). The
    arguments are those of :func:`motion`.
    """
    tree = robot.arrays
    return LinkFrames(tree.index, *kernels.link_frames(
        *motion(robot, base, base_pitch, joints, base_yaw).args(tree)))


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


def robot_wrench(robot: Robot3D, moving: Motion) -> Wrench3D:
    """
    Return the ground reaction the whole robot needs in the motion ``moving``.

    Each link's force ``f = m (c'' + g e_z)`` at its centre of mass c, its moment ``c x f``
    about the world origin and its spin ``R (I b' + b x I b)`` (body rates b = R^T w),
    summed over the links in the URDF's order.
    """
    tree = robot.arrays
    return Wrench3D(*kernels.wrench(*moving.args(tree), tree.mass_index, tree.mass, tree.com,
                                    tree.inertia, GRAVITY_M_S2))


def joint_torques(robot: Robot3D, moving: Motion, ground) -> dict:
    """
    Return each moving joint's torque (n,) for the motion, given the ground's wrench on links.

    The backward pass of the Newton-Euler recursion: a joint's parent must supply what the
    subtree below the joint needs (the links' reactions of :func:`robot_wrench`, summed)
    less what the ground gives it; the torque is the joint axis u (world) . (M_sub - p_joint
    x F_sub), the moment about the joint's origin p_joint. ``ground`` maps a link name to
    the (force, moment about the origin) (3, n) the ground exerts on it (the feet); the sign
    is that of MuJoCo's generalised forces (the parent turns the child about +u).
    """
    tree = robot.arrays
    names = list(ground)
    pushes = np.zeros((len(moving.base), len(names), 2, 3))
    for g, name in enumerate(names):
        pushes[:, g, 0], pushes[:, g, 1] = np.asarray(ground[name][0]).T, np.asarray(
            ground[name][1]).T
    out = kernels.torques(*moving.args(tree), tree.mass_index, tree.mass, tree.com,
                          tree.inertia, GRAVITY_M_S2,
                          np.array([tree.index[name] for name in names], dtype=np.int64),
                          pushes)
    return {joint.name: out[:, j] for j, joint in enumerate(robot.joints)
            if joint.axis is not None}
