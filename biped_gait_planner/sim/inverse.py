"""
The exact ZMP of a planned motion by MuJoCo inverse dynamics (SPEC 15: physics is the contract).

The plan fixes the whole motion: the base from hip x, z and pitch, the joints from their
planned positions, velocities and accelerations. ``mujoco.mj_inverse`` with every constraint
disabled (no contacts, no joint limits) returns the generalised forces that motion needs; those
of the three unactuated base joints can only come from the ground, so they are its reaction:
force x, force z and the moment about +y through the pelvis origin. The ZMP on a horizontal
plane z = h is the point of it about which that reaction has no moment; on the plan's support
line (the sole, the tread, rear toe to front heel) it is :func:`exact_zmp_on_support`.

A 3D walk (``walk.lateral``) is played on ``urdf/biped.urdf`` on a free base: the six base
forces are the ground's whole reaction, force and moment, and :func:`exact_zmp_xy` its ZMP
(x on the support line, y there), as :func:`~biped_gait_planner.core.lateral.zmp_xy` of the
plan's own model.
"""

import functools

import mujoco
import numpy as np

from .model import FREE_BASE, Robot, robot_spec, robot_spec_3d, zmp_x_of_wrench
from ..core.body3d import Wrench3D
from ..core.dynamics import GRAVITY_M_S2, Wrench, zmp_on_line
from ..core.lateral import zmp_xy
from ..core.legs3d import FEET
from ..core.stability import contact_points, support

#: Contacts, joint limits and actuators are off: the bodies' dynamics and gravity are left.
INVERSE_DISABLE_FLAGS = (mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
                         | mujoco.mjtDisableBit.mjDSBL_CONTACT
                         | mujoco.mjtDisableBit.mjDSBL_ACTUATION)


@functools.lru_cache(maxsize=1)
def inverse_robot() -> Robot:
    """Return the robot without ground or servos, constraints disabled (shared, read only)."""
    model = robot_spec().compile()
    model.opt.disableflags |= INVERSE_DISABLE_FLAGS
    return Robot.of(model)


def planned_state(robot: Robot, samples):
    """
    Return qpos, qvel, qacc (n, nv) of the planned motion of ``samples`` (a plan's Samples).

    The base is (hip_x, hip_z, hip_pitch) of the Cartesian channels, the joints JOINT_NAMES.
    """
    n = len(samples.t_s)
    m = robot.model
    qpos = np.zeros((n, m.nq))
    qvel = np.zeros((n, m.nv))
    qacc = np.zeros((n, m.nv))
    for out, adr, base, joints in (
            (qpos, robot.base_qpos, samples.position, samples.joint_position),
            (qvel, robot.base_dof, samples.velocity, samples.joint_velocity),
            (qacc, robot.base_dof, samples.acceleration, samples.joint_acceleration)):
        out[:, adr] = base[:, 6:9]
    qpos[:, robot.joint_qpos] = samples.joint_position
    qvel[:, robot.joint_dof] = samples.joint_velocity
    qacc[:, robot.joint_dof] = samples.joint_acceleration
    return qpos, qvel, qacc


def base_reaction(robot: Robot, qpos, qvel, qacc) -> np.ndarray:
    """
    Return the ground reaction (n, 3) that the motion (qpos, qvel, qacc) needs.

    Columns: force x (N), force z (N), moment about +y through the pelvis origin (N m): the
    generalised forces of the base joints from ``mj_inverse`` on ``robot`` (whose model must
    have its constraints disabled, as :func:`inverse_robot`'s).
    """
    m = robot.model
    data = mujoco.MjData(m)
    qpos, qvel, qacc = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (qpos, qvel, qacc))
    out = np.empty((len(qpos), 3))
    for k in range(len(qpos)):
        data.qpos[:] = qpos[k]
        data.qvel[:] = qvel[k]
        data.qacc[:] = qacc[k]
        mujoco.mj_inverse(m, data)
        out[k] = data.qfrc_inverse[robot.base_dof]
    return out


def zmp_x_of_motion(robot: Robot, qpos, qvel, qacc, height_m=0.0) -> np.ndarray:
    """
    Return the ZMP x on the plane z = ``height_m`` (scalar or per sample) of a motion.

    ``qpos``, ``qvel``, ``qacc`` are (n, nq) / (n, nv) states of ``robot`` (constraints
    disabled).
    """
    qpos = np.atleast_2d(np.asarray(qpos, dtype=float))
    r = base_reaction(robot, qpos, qvel, qacc)
    return zmp_x_of_wrench(qpos[:, robot.base_qpos[0]], qpos[:, robot.base_qpos[1]],
                           r[:, 0], r[:, 1], r[:, 2], height_m)


def planned_zmp_x(plan, t_s, height_m=0.0) -> np.ndarray:
    """
    Return the exact ZMP x of a plan at times ``t_s`` on the plane z = ``height_m``.

    Parameters
    ----------
    plan : WalkPlan
        The plan (its URDF robot: ``urdf/biped_sagittal.urdf``).
    t_s : array_like
        Walk times (clamped to the walk as by ``plan.sample``).
    height_m : float or array_like
        Height of the plane, one value or one per time.

    Returns
    -------
    numpy.ndarray
        The ZMP x per time (m).

    """
    robot = inverse_robot()
    state = planned_state(robot, plan.sample(np.atleast_1d(np.asarray(t_s, dtype=float))))
    return zmp_x_of_motion(robot, *state, height_m=height_m)


def zmp_on_support(sup, rows, base_x, base_z, reaction) -> np.ndarray:
    """
    Return the x on the support line where a ground reaction has no moment (SPEC 15).

    ``reaction`` (n, 3) holds the base joints' generalised forces (force x, force z, moment
    about the pelvis origin ``(base_x, base_z)``); ``sup`` is the plan's :class:`Support` and
    ``rows`` the samples of it that the reaction belongs to. NaN where the reaction has no
    vertical force.
    """
    fx, fz = reaction[:, 0], reaction[:, 1]
    wrench = Wrench(fx, fz, reaction[:, 2] + base_z * fx - base_x * fz)
    with np.errstate(divide='ignore', invalid='ignore'):
        return zmp_on_line(wrench, sup.rear_x_m[rows], sup.rear_z_m[rows], sup.slope[rows])


def exact_zmp_on_support(plan, t_s) -> np.ndarray:
    """
    Return the exact ZMP x of a plan at times ``t_s`` on its support line.

    The line is that of ``core.stability.support`` at each time (the line the plan's own
    ``zmp_x_m`` is taken on), so on stairs and rough ground the two compare directly.
    """
    robot = inverse_robot()
    samples = plan.sample(np.atleast_1d(np.asarray(t_s, dtype=float)))
    sup = support(contact_points(plan, samples.t_s, samples.position))
    reaction = base_reaction(robot, *planned_state(robot, samples))
    return zmp_on_support(sup, slice(None), samples.position[:, 6], samples.position[:, 7],
                          reaction)


@functools.lru_cache(maxsize=1)
def inverse_model_3d() -> mujoco.MjModel:
    """Return the 3D robot on its free base, constraints disabled, the core's gravity."""
    model = robot_spec_3d().compile()
    model.opt.disableflags |= INVERSE_DISABLE_FLAGS
    model.opt.gravity[:] = (0.0, 0.0, -GRAVITY_M_S2)
    return model


def planned_state_3d(model: mujoco.MjModel, plan, samples):
    """
    Return qpos, qvel, qacc of a 3D plan's ``samples`` on the free-base model.

    The base is at (hip_x, hip_y, hip_z), turned by hip_yaw and pitched by hip_pitch (its
    rates in the pelvis frame, as MuJoCo's free joint has them); the joints are the plan's
    ``joint_names``.
    """
    n = len(samples.t_s)
    col = {name: i for i, name in enumerate(plan.channels)}
    xyz = [col['hip_x'], col['hip_y'], col['hip_z']]
    pitch = col['hip_pitch']
    qpos, qvel, qacc = np.zeros((n, model.nq)), np.zeros((n, model.nv)), np.zeros((n, model.nv))
    base = model.joint(FREE_BASE)
    q0, v0 = int(base.qposadr[0]), int(base.dofadr[0])
    qpos[:, q0:q0 + 3] = samples.position[:, xyz]
    p, v, a = (x[:, pitch] for x in (samples.position, samples.velocity, samples.acceleration))
    yaw = [x[:, col['hip_yaw']]
           for x in (samples.position, samples.velocity, samples.acceleration)]
    # Rz(yaw) Ry(pitch): the quaternion qz qy; the body rates (-yaw' sin p, p', yaw' cos p).
    cz, sz, cy, sy = np.cos(0.5 * yaw[0]), np.sin(0.5 * yaw[0]), np.cos(0.5 * p), np.sin(0.5 * p)
    qpos[:, q0 + 3:q0 + 7] = np.column_stack([cz * cy, -sz * sy, cz * sy, sz * cy])
    for out, values in ((qvel, samples.velocity), (qacc, samples.acceleration)):
        out[:, v0:v0 + 3] = values[:, xyz]
    qvel[:, v0 + 3:v0 + 6] = np.column_stack([-yaw[1] * np.sin(p), v, yaw[1] * np.cos(p)])
    qacc[:, v0 + 3:v0 + 6] = np.column_stack([
        -yaw[2] * np.sin(p) - yaw[1] * v * np.cos(p), a,
        yaw[2] * np.cos(p) - yaw[1] * v * np.sin(p)])
    for j, name in enumerate(plan.joint_names):
        joint = model.joint(name)
        qpos[:, joint.qposadr[0]] = samples.joint_position[:, j]
        qvel[:, joint.dofadr[0]] = samples.joint_velocity[:, j]
        qacc[:, joint.dofadr[0]] = samples.joint_acceleration[:, j]
    return qpos, qvel, qacc


def reaction_3d(model: mujoco.MjModel, qpos, qvel, qacc) -> Wrench3D:
    """
    Return the ground reaction a free-base motion needs, about the world origin.

    ``mj_inverse``'s base forces are the force (world frame) and the moment about the pelvis
    origin in the pelvis frame; the moment is turned to the world and moved to the origin.
    """
    data = mujoco.MjData(model)
    base = model.joint(FREE_BASE)
    q0, v0 = int(base.qposadr[0]), int(base.dofadr[0])
    force, moment = np.empty((len(qpos), 3)), np.empty((len(qpos), 3))
    rotation = np.empty(9)
    for k in range(len(qpos)):
        data.qpos[:], data.qvel[:], data.qacc[:] = qpos[k], qvel[k], qacc[k]
        mujoco.mj_inverse(model, data)
        force[k] = data.qfrc_inverse[v0:v0 + 3]
        mujoco.mju_quat2Mat(rotation, qpos[k, q0 + 3:q0 + 7])
        moment[k] = rotation.reshape(3, 3) @ data.qfrc_inverse[v0 + 3:v0 + 6]
    return Wrench3D(force, moment + np.cross(qpos[:, q0:q0 + 3], force))


def exact_zmp_xy(plan, t_s):
    """
    Return the exact ZMP (x, y) of a 3D plan at ``t_s``: x on its support line, y there.

    MuJoCo's inverse dynamics of ``urdf/biped.urdf`` for the planned motion.
    """
    model = inverse_model_3d()
    samples = plan.sample(np.atleast_1d(np.asarray(t_s, dtype=float)))
    sup = support(contact_points(plan, samples.t_s, samples.position))
    return zmp_xy(reaction_3d(model, *planned_state_3d(model, plan, samples)), sup)


def efforts_of_motion(model: mujoco.MjModel, qpos, qvel, qacc, joint_names,
                      loads) -> np.ndarray:
    """
    Return MuJoCo's joint torques (n, joints) of a motion on the ground's foot loads.

    ``mj_inverse`` (constraints disabled) gives the generalised forces of the motion with
    the base carrying the whole reaction; the ground's wrench on each foot
    (:class:`~biped_gait_planner.core.efforts.FootLoads`: force at its CoP, the rest a couple)
    takes ``J_p^T F + J_r^T C`` of it off, J the foot body's Jacobian at the CoP.
    """
    data = mujoco.MjData(model)
    dofs = [int(model.joint(name).dofadr[0]) for name in joint_names]
    feet = [model.body(f'{side}_foot').id for side in FEET]
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    out = np.empty((len(qpos), len(dofs)))
    for k in range(len(qpos)):
        data.qpos[:], data.qvel[:], data.qacc[:] = qpos[k], qvel[k], qacc[k]
        mujoco.mj_inverse(model, data)
        tau = data.qfrc_inverse.copy()
        for foot, body in enumerate(feet):
            point = loads.cop_m[k, foot]
            if not np.isfinite(point).all():
                continue
            force = loads.force_n[k, foot]
            couple = loads.moment_nm[k, foot] - np.cross(point, force)
            mujoco.mj_jac(model, data, jacp, jacr, point, body)
            tau -= jacp.T @ force + jacr.T @ couple
        out[k] = tau[dofs]
    return out
