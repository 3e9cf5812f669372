"""
The sagittal robot in MuJoCo: the URDF on a planar floating base, the terrain of a plan, servos.

Loading the URDF alone welds its root link ``pelvis`` to the world. :func:`robot_spec` keeps it
a body (``fusestatic`` off) and gives it three unactuated joints, slide x, slide z and hinge y
in that order, so that the pelvis origin (the hip point) is at ``(qpos[0], qpos[1])`` with
pitch ``qpos[2]``: the plan's hip_x, hip_z and hip_pitch. Only the foot boxes collide, and only
with the ground and terrain; any other body of the robot that touches them makes a contact
that the simulation reads as a fall.
"""

from dataclasses import dataclass
from pathlib import Path
import sys

import mujoco
import numpy as np

from ..core.errors import ParameterError
from ..core.legs import JOINT_NAMES

URDF_NAME = 'biped_sagittal.urdf'
#: The 3D robot (walk.lateral) on a free base: joint ``base`` (qpos x, y, z, quaternion).
URDF_3D_NAME = 'biped.urdf'
FREE_BASE = 'base'
#: Smallest mass and inertia of a body: the URDF's massless yaw and roll housings (between
#: two joints) must have some in MuJoCo; 1e-9 kg changes no reaction measurably.
BOUND_MASS_KG = 1e-9
BOUND_INERTIA_KG_M2 = 1e-12
#: The planar floating base: slide x, slide z, hinge y (unactuated), in qpos / qvel order.
BASE_JOINTS = ('base_x', 'base_z', 'base_pitch')
FOOT_BODIES = ('left_foot', 'right_foot')
#: Sliding, torsional and rolling friction of the ground and the soles (MuJoCo takes the max).
GROUND_FRICTION = (1.0, 0.005, 0.0001)
#: Contact softness of the ground and the soles (MuJoCo solref): time constant 4 ms (16 time
#: steps of 0.25 ms) and damping ratio 1. MuJoCo's default 20 ms lets the servos rock the
#: robot standing on both feet with a growing oscillation; 2 ms makes the soles chatter.
CONTACT_SOLREF = (0.004, 1.0)
#: Reflected rotor inertia of each joint's servo (kg m^2; not in the URDF). Without it the
#: 0.5 kg foot on a stiff servo bounces on the ground at heel strike (about 125 Hz) and
#: slides; MuJoCo adds it to the joint alone, so the ground reaction of a motion is unchanged.
ARMATURE_KG_M2 = 0.01
#: Collision bits: the ground collides with feet and bodies; feet and bodies never with each
#: other (``contype`` of one & ``conaffinity`` of the other).
GROUND_BIT, FOOT_BIT, BODY_BIT = 1, 2, 4
#: Half width (y) of terrain boxes and how far they reach before the start and past the goal.
TERRAIN_HALF_WIDTH_M = 0.5
TERRAIN_MARGIN_M = 1.0
#: Depth of terrain boxes below the floor (they reach from their top down to it and beyond).
TERRAIN_DEPTH_M = 0.05
#: Grid of the search for the steps of a height profile, and the bisection tolerance.
PROFILE_GRID_M = 0.005
PROFILE_TOLERANCE_M = 1e-10
#: URDF dimensions must equal the parameters to this tolerance.
DIMENSION_TOLERANCE_M = 1e-6


def urdf_path(name: str = URDF_NAME) -> Path:
    """
    Return the path of a shipped URDF: the source tree's, else the installed share.

    ``name`` is ``biped_sagittal.urdf`` (default) or ``biped.urdf``.

    Raises
    ------
    FileNotFoundError
        When neither exists.

    """
    here = Path(__file__).resolve()
    candidates = [here.parents[2] / 'urdf' / name,
                  Path(sys.prefix) / 'share' / 'biped_gait_planner' / 'urdf' / name]
    candidates += [parent / 'share' / 'biped_gait_planner' / 'urdf' / name
                   for parent in here.parents]
    for path in candidates:
        if path.is_file():
            return path
    raise FileNotFoundError(f'{name} not found (looked in {candidates[0].parent} and '
                            f'the share folders)')


@dataclass(frozen=True)
class TerrainBox:
    """
    A terrain box: its top face spans ``x_lo_m`` .. ``x_hi_m`` in x and reaches the floor.

    The top face is the line through ``(x_mid, top_m)`` with pitch ``slope_rad`` (positive:
    descending forward, as a foot's pitch), ``x_mid`` the middle of the span.
    """

    x_lo_m: float
    x_hi_m: float
    top_m: float
    slope_rad: float = 0.0

    def surface_z(self, x):
        """Return the height of the top face at ``x``."""
        return self.top_m - np.tan(self.slope_rad) * (np.asarray(x) - 0.5 * (
            self.x_lo_m + self.x_hi_m))


def _profile_steps(height, x_lo, x_hi, grid_m):
    """
    Return the level pieces (x_lo, x_hi, height) of a piecewise constant ``height(x)``.

    Changes are found on a grid and located by bisection; pieces at zero are left out.
    """
    x = np.arange(x_lo, x_hi + grid_m, grid_m)
    h = height(x)
    edges = [x_lo]
    for i in np.flatnonzero(np.diff(h) != 0.0):
        a, b = x[i], x[i + 1]
        ha = h[i]
        while b - a > PROFILE_TOLERANCE_M:
            m = 0.5 * (a + b)
            if height(np.array([m]))[0] == ha:
                a = m
            else:
                b = m
        edges.append(b)
    edges.append(x[-1])
    pieces = []
    for a, b in zip(edges[:-1], edges[1:]):
        level = float(height(np.array([0.5 * (a + b)]))[0])
        if level != 0.0:
            pieces.append((float(a), float(b), level))
    return pieces


def terrain_boxes(plan):
    """
    Return the terrain of a plan as :class:`TerrainBox` rows and the floor height.

    ``stairs`` (and any height profile of :class:`~biped_gait_planner.core.terrain.Ground`):
    one box per tread, from the riser found on the profile; ``obstacles``: the boxes of
    ``Ground.boxes``; ``rough``: one (tilted) patch per foothold, out to the middles between
    neighbouring footholds (the nearest foothold's plane, as the planner's clearance check),
    over a floor below all of them.

    Returns
    -------
    tuple
        (boxes, floor_z_m): a tuple of :class:`TerrainBox` and the floor plane's height.

    """
    ground = plan.ground
    x_lo = min(plan.start_x_m, plan.footholds[0].x_m) - TERRAIN_MARGIN_M
    x_hi = max(plan.goal_x_m, plan.footholds[-1].x_m) + TERRAIN_MARGIN_M
    boxes = []
    if plan.params.terrain.type == 'rough':
        xs, rows = [], []
        for hold in plan.footholds:
            if xs and abs(hold.x_m - xs[-1]) < 1e-9:
                continue
            xs.append(hold.x_m)
            rows.append(hold)
        cuts = [x_lo] + [0.5 * (a + b) for a, b in zip(xs[:-1], xs[1:])] + [x_hi]
        for hold, a, b in zip(rows, cuts[:-1], cuts[1:]):
            mid = 0.5 * (a + b)
            top = hold.height_m - np.tan(hold.slope_rad) * (mid - hold.x_m)
            boxes.append(TerrainBox(float(a), float(b), float(top), float(hold.slope_rad)))
        lowest = min(min(box.surface_z(box.x_lo_m), box.surface_z(box.x_hi_m))
                     for box in boxes)
        return tuple(boxes), float(min(0.0, lowest) - TERRAIN_DEPTH_M)
    grid = min(PROFILE_GRID_M, 0.25 * plan.params.step.length_m)
    for a, b, level in _profile_steps(ground.height, x_lo, x_hi, grid):
        boxes.append(TerrainBox(a, b, level))
    for a, b, level in ground.boxes():
        boxes.append(TerrainBox(float(a), float(b), float(level)))
    return tuple(boxes), 0.0


@dataclass(frozen=True, eq=False)
class Robot:
    """
    A compiled model of the robot and the indices the simulation and inverse dynamics use.

    ``base_qpos`` / ``base_dof`` are the addresses of BASE_JOINTS, ``joint_qpos`` /
    ``joint_dof`` those of JOINT_NAMES; ``foot_body`` the ids of FOOT_BODIES and
    ``foot_geom`` of their sole boxes; ``body_geom`` marks the robot geoms that are not feet
    (their ground contact is a fall); ``ground_geom`` the ground and terrain geoms.
    """

    model: mujoco.MjModel
    base_qpos: np.ndarray
    base_dof: np.ndarray
    joint_qpos: np.ndarray
    joint_dof: np.ndarray
    foot_body: np.ndarray
    foot_geom: np.ndarray
    body_geom: np.ndarray
    ground_geom: np.ndarray

    @classmethod
    def of(cls, model: mujoco.MjModel) -> 'Robot':
        """Return the :class:`Robot` of a model compiled from :func:`robot_spec`."""
        def addresses(names):
            ids = [model.joint(name).id for name in names]
            return (np.array([model.jnt_qposadr[i] for i in ids]),
                    np.array([model.jnt_dofadr[i] for i in ids]))

        base_qpos, base_dof = addresses(BASE_JOINTS)
        joint_qpos, joint_dof = addresses(JOINT_NAMES)
        feet = np.array([model.body(name).id for name in FOOT_BODIES])
        soles = np.array([np.flatnonzero(model.geom_bodyid == foot)[0] for foot in feet])
        robot_geom = model.geom_bodyid > 0
        body_geom = robot_geom & ~np.isin(model.geom_bodyid, feet)
        return cls(model=model, base_qpos=base_qpos, base_dof=base_dof,
                   joint_qpos=joint_qpos, joint_dof=joint_dof, foot_body=feet,
                   foot_geom=soles, body_geom=body_geom, ground_geom=~robot_geom)

    def effort_limit_nm(self) -> np.ndarray:
        """Return the URDF effort limit of each joint of JOINT_NAMES (inf: none)."""
        m = self.model
        out = []
        for name in JOINT_NAMES:
            j = m.joint(name).id
            out.append(float(m.jnt_actfrcrange[j, 1]) if m.jnt_actfrclimited[j] else np.inf)
        return np.array(out)


def check_dimensions(model: mujoco.MjModel, params) -> None:
    """
    Raise ParameterError when the legs or feet of ``params`` are not those of ``model``.

    The simulated robot is the URDF (sagittal or 3D); a plan for other dimensions cannot be
    played on it. The lengths are taken in the straight-legged pose (every joint at 0); the
    sole's width counts for a 3D walk only.
    """
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    z = {name: data.xpos[model.body(name).id][2]
         for name in ('left_thigh', 'left_shank', 'left_foot')}
    geom = int(np.flatnonzero(model.geom_bodyid == model.body('left_foot').id)[0])
    half = model.geom_size[geom]
    centre = model.geom_pos[geom]
    checks = [('leg.thigh_length_m', z['left_thigh'] - z['left_shank'],
               params.leg.thigh_length_m),
              ('leg.shank_length_m', z['left_shank'] - z['left_foot'],
               params.leg.shank_length_m),
              ('foot.ankle_height_m', -(centre[2] - half[2]), params.foot.ankle_height_m),
              ('foot.heel_length_m', -(centre[0] - half[0]), params.foot.heel_length_m),
              ('foot.toe_length_m', centre[0] + half[0], params.foot.toe_length_m)]
    if params.walk.lateral:
        checks.append(('foot.width_m', 2.0 * half[1], params.foot.width_m))
    for name, urdf, value in checks:
        if abs(urdf - value) > DIMENSION_TOLERANCE_M:
            raise ParameterError(name, value, f"must be the URDF's {urdf:g} m to simulate "
                                              'the plan on it')


def robot_spec(path=None) -> mujoco.MjSpec:
    """
    Return the URDF as a spec on a planar floating base, with the collision bits set.

    Parameters
    ----------
    path : str or os.PathLike, optional
        The URDF; default :func:`urdf_path`.

    """
    spec = mujoco.MjSpec.from_file(str(path or urdf_path()))
    spec.compiler.fusestatic = False
    pelvis = spec.body('pelvis')
    for name, kind, axis in zip(BASE_JOINTS, (mujoco.mjtJoint.mjJNT_SLIDE,
                                              mujoco.mjtJoint.mjJNT_SLIDE,
                                              mujoco.mjtJoint.mjJNT_HINGE),
                                ((1, 0, 0), (0, 0, 1), (0, 1, 0))):
        pelvis.add_joint(name=name, type=kind, axis=list(axis))
    _collision_bits(spec)
    return spec


def robot_spec_3d(path=None) -> mujoco.MjSpec:
    """
    Return the 3D URDF (``biped.urdf``) as a spec on a free base, with the collision bits set.

    The free joint ``base`` puts the pelvis origin (the hip point) at ``qpos[0:3]`` with the
    orientation quaternion ``qpos[3:7]``; its rates are ``qvel[0:3]`` (world) and
    ``qvel[3:6]`` (angular, in the pelvis frame).
    """
    spec = mujoco.MjSpec.from_file(str(path or urdf_path(URDF_3D_NAME)))
    spec.compiler.fusestatic = False
    spec.compiler.boundmass = BOUND_MASS_KG
    spec.compiler.boundinertia = BOUND_INERTIA_KG_M2
    spec.body('pelvis').add_freejoint(name=FREE_BASE)
    _collision_bits(spec)
    return spec


def _collision_bits(spec: mujoco.MjSpec) -> None:
    """Give every geom the ground friction and softness; feet and bodies their bits."""
    feet = {spec.body(name).name for name in FOOT_BODIES}
    for body in spec.bodies:
        for geom in body.geoms:
            geom.friction = list(GROUND_FRICTION)
            geom.solref = list(CONTACT_SOLREF)
            geom.contype = FOOT_BIT if body.name in feet else BODY_BIT
            geom.conaffinity = GROUND_BIT


def add_ground(spec: mujoco.MjSpec, boxes=(), floor_z_m: float = 0.0) -> None:
    """Add the floor plane at ``floor_z_m`` and the terrain boxes (static, world body)."""
    world = spec.worldbody
    kw = {'friction': list(GROUND_FRICTION), 'solref': list(CONTACT_SOLREF),
          'contype': GROUND_BIT, 'conaffinity': FOOT_BIT | BODY_BIT}
    world.add_geom(name='floor', type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 1.0],
                   pos=[0.0, 0.0, floor_z_m], **kw)
    tops = [max(box.surface_z(box.x_lo_m), box.surface_z(box.x_hi_m)) for box in boxes]
    half_depth = 0.5 * (max(tops, default=0.0) - floor_z_m + TERRAIN_DEPTH_M)
    for i, box in enumerate(boxes):
        q = box.slope_rad
        mid = 0.5 * (box.x_lo_m + box.x_hi_m)
        half_length = 0.5 * (box.x_hi_m - box.x_lo_m) / np.cos(q)
        # The box's z axis is the top face's normal (sin q, 0, cos q).
        centre = [mid - half_depth * np.sin(q), 0.0, box.top_m - half_depth * np.cos(q)]
        world.add_geom(name=f'terrain_{i}', type=mujoco.mjtGeom.mjGEOM_BOX,
                       size=[half_length, TERRAIN_HALF_WIDTH_M, half_depth], pos=centre,
                       quat=[np.cos(0.5 * q), 0.0, np.sin(0.5 * q), 0.0], **kw)


def add_servos(spec: mujoco.MjSpec, kp_nm_per_rad: float, kv_nm_s_per_rad: float,
               armature_kg_m2: float = ARMATURE_KG_M2, joints=JOINT_NAMES) -> None:
    """
    Add three actuators per joint: ``<joint>_position`` (kp), ``_velocity`` (kv), ``_effort``.

    With ctrl = (planned positions, velocities, efforts) (:func:`servo_controls`) their sum
    is the servo torque ``kp (q_plan - q) + kv (v_plan - v) + effort_plan``, limited by the
    URDF effort of the joint; the efforts are the planned feedforward torques (zero: none).
    Each joint gets the servo's rotor inertia ``armature_kg_m2``. ``joints``: the six
    sagittal joints, or the 3D robot's twelve.
    """
    for name in joints:
        spec.joint(name).armature = armature_kg_m2
    for name in joints:
        act = spec.add_actuator(name=name + '_position', target=name,
                                trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=kp_nm_per_rad, kv=0.0)
    for name in joints:
        act = spec.add_actuator(name=name + '_velocity', target=name,
                                trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_velocity(kv=kv_nm_s_per_rad)
    for name in joints:
        act = spec.add_actuator(name=name + '_effort', target=name,
                                trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_motor()


def servo_controls(samples, feedforward: bool = True) -> np.ndarray:
    """
    Return the servos' ctrl rows (n, 3 joints) of a plan's samples (:func:`add_servos`).

    The planned joint positions and velocities, and the planned efforts fed forward
    (``feedforward``) or zeros.
    """
    effort = samples.joint_effort if feedforward else np.zeros_like(samples.joint_velocity)
    return np.hstack([samples.joint_position, samples.joint_velocity, effort])


def zmp_x_of_wrench(base_x, base_z, force_x, force_z, moment_y, height_m):
    """
    Return the x on the plane z = ``height_m`` about which a ground reaction has no y moment.

    The reaction is given as the generalised forces of the planar base: force x, force z and
    the moment about +y through the pelvis origin ``(base_x, base_z)``. Its moment about a
    point P = (p, h) is ``M + (z_b - h) F_x - (x_b - p) F_z``, zero at
    ``p = x_b - (M + (z_b - h) F_x) / F_z``.
    """
    with np.errstate(divide='ignore', invalid='ignore'):
        return base_x - (moment_y + (base_z - height_m) * force_x) / force_z
