"""
Play a 3D plan (``walk.lateral``) on ``urdf/biped.urdf`` in MuJoCo, free-standing.

The robot has a free base (no boom, no planar constraint) and twelve position servos (the gains
of the sagittal simulation, :mod:`.simulate`); the soles are boxes ``foot.width_m`` wide. It
stands ``SETTLE_S`` in the plan's initial pose, walks, and stands ``STAND_S``. It falls when
a body other than a foot touches the ground, the pelvis drops more than ``FALL_DROP_M`` below
the planned hip, pitches or rolls more than ``FALL_PITCH_RAD`` / ``FALL_ROLL_RAD``, or both
feet are off the ground for ``FALL_AIRBORNE_S``.

Nothing turns the robot about the vertical but the ground, which the soles hold by friction:
their contacts carry torsional friction (``condim`` 4; SPEC 16's
0.02 m by default, :mod:`.settings`). With MuJoCo's default three-dimensional contacts the
stance foot turned on the ground by up to 0.06 rad a step and the robot drifted 60 mm off the
plan (second release, kp 5000); MuJoCo's no-slip solver cut the drift on level ground too, but
tipped the robot over on the stairs' box contacts.
"""

from dataclasses import dataclass, fields
import math

import mujoco
import numpy as np

from .inverse import planned_state_3d
from .model import (add_ground, add_servos, check_dimensions, FOOT_BODIES, robot_spec_3d,
                    servo_controls, terrain_boxes)
from .settings import apply_push, configure, PUSH_BODY, set_damping, SimSettings
from .simulate import (_finite, FALL_AIRBORNE_S, FALL_DROP_M, FALL_PITCH_RAD, FEET,
                       MAX_TIMESTEP_S, MIN_LOAD_FRACTION, SETTLE_S, STAND_S, TIMESTEP_S)
from ..core.body3d import Wrench3D
from ..core.errors import ParameterError
from ..core.lateral import zmp_xy
from ..core.stability import contact_points, support
from ..core.walk import Samples, WalkPlan

#: A pelvis rolled this far is a fall (SPEC 15).
FALL_ROLL_RAD = 0.5


def _roll_pitch(xmat):
    """Return roll and pitch (about x then y, as the plan's) of rotation matrices (n, 9)."""
    r = np.asarray(xmat).reshape(-1, 3, 3)
    return np.arctan2(r[:, 2, 1], r[:, 2, 2]), -np.arcsin(np.clip(r[:, 2, 0], -1.0, 1.0))


@dataclass(frozen=True)
class SimReport3D:
    """
    What a simulated 3D walk did (SPEC 15); errors over the walk, times on its clock.

    ``settings`` is the :class:`~.settings.SimSettings` played (a dict in the JSON),
    ``kv_nm_s_per_rad`` the servo damping of each joint. ``base_*_error`` are max |simulated -
    planned| pelvis position (m) and roll and pitch (rad; the plan's are 0 and hip_pitch);
    ``end_base_error_m`` the pelvis's distance from the planned one at the last sample;
    ``max_yaw_rad`` the largest pelvis yaw off the planned ``hip_yaw``. ``max_slip_m`` is the
    largest horizontal drift of a foot against its planned track within one contact phase;
    ``max_foot_roll_rad`` and ``max_foot_pitch_rad`` the largest unplanned foot roll and pitch
    in contact. ``cop_error_x_m`` / ``cop_error_y_m``:
    max (and RMS, ``cop_rms_error_*``) |CoP - planned ZMP| in single support (the CoP of
    the simulated ground reaction on the planned support, where it carries
    MIN_LOAD_FRACTION of the weight and only the stance sole touches, as planned).
    ``settings.feedforward``: whether the servos were fed the planned efforts.
    """

    fell: bool
    fall_time_s: float
    fall_reason: str
    walk_duration_s: float
    simulated_until_s: float
    timestep_s: float
    settings: SimSettings
    kv_nm_s_per_rad: dict
    base_x_error_m: float
    base_y_error_m: float
    base_z_error_m: float
    end_base_error_m: float
    base_roll_error_rad: float
    base_pitch_error_rad: float
    max_yaw_rad: float
    max_slip_m: float
    max_foot_roll_rad: float
    max_foot_pitch_rad: float
    cop_error_x_m: float
    cop_error_y_m: float
    cop_rms_error_x_m: float
    cop_rms_error_y_m: float
    peak_torque_nm: dict
    num_samples: int

    def to_mapping(self) -> dict:
        """Return the report as a JSON-ready dict (non-finite numbers as None)."""
        out = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == 'settings':
                value = value.to_mapping()
            elif isinstance(value, dict):
                value = {k: _finite(v) for k, v in value.items()}
            elif isinstance(value, float):
                value = _finite(value)
            out[f.name] = value
        return out

    def describe(self) -> str:
        """Return a short human summary."""
        head = (f'fell at t = {self.fall_time_s:.3f} s: {self.fall_reason}' if self.fell
                else f'walked in 3D: {self.walk_duration_s:.2f} s without a fall')
        mm = 1000.0
        return '\n'.join([
            head,
            f'base error: x {mm * self.base_x_error_m:.1f} mm, y {mm * self.base_y_error_m:.1f}'
            f' mm, z {mm * self.base_z_error_m:.1f} mm, roll {self.base_roll_error_rad:.3f} '
            f'rad, pitch {self.base_pitch_error_rad:.3f} rad, yaw {self.max_yaw_rad:.3f} rad',
            f'feet in contact: slip {mm * self.max_slip_m:.1f} mm, unplanned roll '
            f'{self.max_foot_roll_rad:.3f} rad, pitch {self.max_foot_pitch_rad:.3f} rad',
            f'CoP - planned ZMP (single support): max x {mm * self.cop_error_x_m:.1f} mm, y '
            f'{mm * self.cop_error_y_m:.1f} mm; rms x {mm * self.cop_rms_error_x_m:.1f} mm, y '
            f'{mm * self.cop_rms_error_y_m:.1f} mm',
            self.settings.describe(self.kv_nm_s_per_rad),
            f'{self.num_samples} samples of {mm * self.timestep_s:g} ms'])


def build_simulation_3d(plan, settings: SimSettings = SimSettings(),
                        timestep_s=TIMESTEP_S) -> mujoco.MjModel:
    """Return the 3D robot on its free base with the plan's ground, ``settings``, options."""
    if not (math.isfinite(timestep_s) and 0.0 < timestep_s <= MAX_TIMESTEP_S):
        raise ParameterError('timestep_s', timestep_s, f'must be > 0 and <= {MAX_TIMESTEP_S} s')
    spec = robot_spec_3d()
    add_ground(spec, *terrain_boxes(plan))
    configure(spec, settings)
    add_servos(spec, settings.kp_nm_per_rad, 0.0, settings.armature_kg_m2,
               joints=plan.joint_names)
    spec.option.timestep = timestep_s
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    model = spec.compile()
    check_dimensions(model, plan.params)
    set_damping(model, planned_state_3d(model, plan, plan.sample(np.zeros(1)))[0][0],
                plan.joint_names, settings)
    return model


def simulate_3d(plan, settings: SimSettings = SimSettings(),
                timestep_s=TIMESTEP_S, settle_s=SETTLE_S, stand_s=STAND_S,
                progress=None) -> SimReport3D:
    """
    Simulate a 3D plan free-standing and return the :class:`SimReport3D`.

    The arguments are those of :func:`~.simulate.simulate_with_trace`.
    """
    m = build_simulation_3d(plan, settings, timestep_s)
    d = mujoco.MjData(m)
    total_s = settle_s + plan.duration_s + stand_s
    if progress is not None:
        progress(0.0, total_s)
    n = int(round(total_s / timestep_s)) + 1
    s = plan.sample(np.arange(n) * timestep_s - settle_s)
    ctrl = servo_controls(s, settings.feedforward)
    d.qpos[:] = planned_state_3d(m, plan, plan.sample(np.zeros(1)))[0][0]
    mujoco.mj_forward(m, d)
    pelvis, feet = m.body(PUSH_BODY).id, [m.body(name).id for name in FOOT_BODIES]
    robot_geom = m.geom_bodyid > 0
    body_geom = robot_geom & ~np.isin(m.geom_bodyid, feet)
    soles = [int(np.flatnonzero(m.geom_bodyid == foot)[0]) for foot in feet]
    joint_dof = [int(m.joint(name).dofadr[0]) for name in plan.joint_names]
    base = np.empty((n, 3))
    base_rot, foot_pos, foot_rot = np.empty((n, 9)), np.empty((n, 2, 3)), np.empty((n, 2, 9))
    reaction, torque = np.empty((n, 6)), np.empty((n, len(joint_dof)))
    touch = np.zeros((n, 2), dtype=bool)
    col = {name: i for i, name in enumerate(plan.channels)}
    hip_z = s.position[:, col['hip_z']]
    every = max(1, int(round(1.0 / timestep_s)))
    reason, airborne, k = None, 0, -1
    for k in range(n):
        d.ctrl[:] = ctrl[k]
        apply_push(d, pelvis, settings, s.t_s[k])
        mujoco.mj_step(m, d)
        base[k], base_rot[k] = d.xpos[pelvis], d.xmat[pelvis]
        foot_pos[k], foot_rot[k] = d.xpos[feet], d.xmat[feet]
        reaction[k] = d.qfrc_constraint[:6]
        torque[k] = d.qfrc_actuator[joint_dof]
        geoms = d.contact.geom[:d.ncon]
        if body_geom[geoms].any():
            hit = geoms[body_geom[geoms]][0]
            reason = f'{m.body(int(m.geom_bodyid[hit])).name} touched the ground'
        touch[k] = [(geoms == sole).any() for sole in soles]
        airborne = 0 if touch[k].any() else airborne + 1
        roll, pitch = (float(a[0]) for a in _roll_pitch(base_rot[k]))
        if reason is None and airborne * timestep_s > FALL_AIRBORNE_S:
            reason = f'both feet were off the ground for {1000.0 * FALL_AIRBORNE_S:.0f} ms'
        if reason is None and base[k, 2] < hip_z[k] - FALL_DROP_M:
            reason = (f'the pelvis dropped {1000.0 * (hip_z[k] - base[k, 2]):.0f} mm below '
                      f'the planned hip (limit {1000.0 * FALL_DROP_M:.0f} mm)')
        if reason is None and abs(pitch) > FALL_PITCH_RAD:
            reason = f'the pelvis pitched {pitch:+.3f} rad (limit {FALL_PITCH_RAD} rad)'
        if reason is None and abs(roll) > FALL_ROLL_RAD:
            reason = f'the pelvis rolled {roll:+.3f} rad (limit {FALL_ROLL_RAD} rad)'
        if d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number:
            reason = 'the simulation diverged (MuJoCo reset it)'
        if reason is not None:
            break
        if progress is not None and k and k % every == 0:
            progress(k * timestep_s, total_s)
    count = k + 1
    return _report(plan, m, s, count, (base, base_rot, foot_pos, foot_rot, reaction, torque,
                                       touch), reason, (timestep_s, settings))


def _report(plan: WalkPlan, m: mujoco.MjModel, s: Samples, count: int, series: tuple,
            reason: str, setup: tuple) -> SimReport3D:
    """Return the :class:`SimReport3D` of the first ``count`` samples."""
    base, base_rot, foot_pos, foot_rot, reaction, torque, touch = (a[:count] for a in series)
    t = s.t_s[:count]
    col = {name: i for i, name in enumerate(plan.channels)}
    pos = s.position[:count]
    walk = (t >= 0.0) & (t <= plan.duration_s + 1e-12)

    def worst(values, mask=walk):
        return float(np.abs(values[mask]).max()) if mask.any() else float('nan')

    errors = [worst(base[:, i] - pos[:, col[f'hip_{axis}']]) for i, axis in enumerate('xyz')]
    roll, pitch = _roll_pitch(base_rot)
    r = base_rot.reshape(-1, 3, 3)
    yaw = np.angle(np.exp(1j * (np.arctan2(r[:, 1, 0], r[:, 0, 0]) - pos[:, col['hip_yaw']])))
    points = contact_points(plan, s.t_s, s.position)
    slip = foot_roll = foot_pitch = 0.0
    for foot, side in enumerate(FEET):
        touching = ~np.isnan(points[foot][0][:count]) & walk
        planned = pos[:, [col[f'{side}_ankle_x'], col[f'{side}_ankle_y']]]
        drift = foot_pos[:, foot, :2] - planned
        edges = np.diff(np.concatenate([[0], touching.astype(np.int8), [0]]))
        for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
            slip = max(slip, float(np.linalg.norm(np.ptp(drift[a:b], axis=0))))
        fr, fp = _roll_pitch(foot_rot[:, foot])
        foot_roll = max(foot_roll, worst(fr, touching))
        foot_pitch = max(foot_pitch, worst(fp - pos[:, col[f'{side}_foot_pitch']], touching))
    moment = np.einsum('nij,nj->ni', r, reaction[:, 3:])  # from the pelvis frame
    wrench = Wrench3D(reaction[:, :3], moment + np.cross(base, reaction[:, :3]))
    cop_x, cop_y = zmp_xy(wrench, support([tuple(c[:count] for c in p) for p in points]))
    weight = float(m.body_subtreemass[0] * -m.opt.gravity[2])
    touching = [~np.isnan(p[0][:count]) for p in points]
    loaded = walk & (touching[0] ^ touching[1]) & (reaction[:, 2] > MIN_LOAD_FRACTION * weight)
    loaded &= (touch[:, 0] == touching[0]) & (touch[:, 1] == touching[1])
    timestep_s, settings = setup
    kv = m.actuator_gainprm[[m.actuator(name + '_velocity').id for name in plan.joint_names], 0]
    error_x, error_y = cop_x - s.zmp_x_m[:count], cop_y - s.zmp_y_m[:count]

    def rms(values):
        return float(np.sqrt(np.mean(values[loaded] ** 2))) if loaded.any() else float('nan')

    return SimReport3D(
        fell=reason is not None, fall_time_s=float(t[-1]) if reason else None,
        fall_reason=reason, walk_duration_s=plan.duration_s, simulated_until_s=float(t[-1]),
        timestep_s=timestep_s, settings=settings,
        kv_nm_s_per_rad={name: float(v) for name, v in zip(plan.joint_names, kv)},
        base_x_error_m=errors[0], base_y_error_m=errors[1], base_z_error_m=errors[2],
        end_base_error_m=float(np.linalg.norm(base[-1] - [pos[-1, col[f'hip_{axis}']]
                                                          for axis in 'xyz'])),
        base_roll_error_rad=worst(roll),
        base_pitch_error_rad=worst(pitch - pos[:, col['hip_pitch']]),
        max_yaw_rad=worst(yaw), max_slip_m=slip, max_foot_roll_rad=foot_roll,
        max_foot_pitch_rad=foot_pitch,
        cop_error_x_m=worst(error_x, loaded), cop_error_y_m=worst(error_y, loaded),
        cop_rms_error_x_m=rms(error_x), cop_rms_error_y_m=rms(error_y),
        peak_torque_nm={name: float(v) for name, v in zip(plan.joint_names, np.abs(
            torque).max(axis=0) if count else np.zeros(len(plan.joint_names)))},
        num_samples=count)
