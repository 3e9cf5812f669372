"""
Play a plan on the URDF robot in MuJoCo and report how it went (``biped_gait simulate``).

The robot stands ``SETTLE_S`` in the plan's initial pose, walks, then stands ``STAND_S`` in
its final pose. Position servos on the six joints (:func:`~.model.add_servos`) are fed the
plan's joint positions and velocities at every time step; the planar base is free. The
simulation stops at a fall: a body other than a foot touching the ground, the pelvis more
than ``FALL_DROP_M`` below the planned hip, pitched more than ``FALL_PITCH_RAD``, or both feet
off the ground for more than ``FALL_AIRBORNE_S``.

Times in the report are on the walk's clock (0 at its start; the settling is negative).
:func:`simulate_with_trace` also returns a :class:`SimTrace`, the time series of the measured
centre of pressure and the pelvis x every ``TRACE_INTERVAL_S`` (for figures; not in the JSON).
"""

from dataclasses import dataclass
import math

import mujoco
import numpy as np

from .inverse import base_reaction, inverse_robot, planned_state, zmp_on_support
from .model import (add_ground, add_servos, check_dimensions, Robot, robot_spec, servo_controls,
                    terrain_boxes)
from .settings import apply_push, configure, PUSH_BODY, set_damping, SimSettings
from ..core.errors import ParameterError
from ..core.legs import JOINT_NAMES
from ..core.phases import StepTimes
from ..core.stability import contact_points, support

#: Simulation time step (s) and the largest one accepted.
TIMESTEP_S = 0.00025
MAX_TIMESTEP_S = 0.00025
#: Standing in the initial pose before the walk and in the final pose after it (s).
SETTLE_S = 0.5
STAND_S = 1.0
#: Fall criteria: the pelvis this far below the planned hip z, or pitched this far.
FALL_DROP_M = 0.10
#: A walk has always a foot on the ground: both feet off it this long is a fall (a hop).
FALL_AIRBORNE_S = 0.1
FALL_PITCH_RAD = 0.5
#: A progress report every this many simulated seconds.
PROGRESS_INTERVAL_S = 1.0
#: The CoP is measured only where the ground carries at least this share of the weight.
MIN_LOAD_FRACTION = 0.05
#: The trace keeps one simulated sample every this many seconds (s).
TRACE_INTERVAL_S = 0.005
FEET = ('left', 'right')


def _finite(value):
    """Return a float, or None for NaN and infinities (JSON has neither)."""
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


@dataclass(frozen=True)
class ContactPhase:
    """
    One planned ground contact of one foot, as simulated.

    ``slip_m`` is the largest horizontal drift of the foot over the ground in the phase (max -
    min of its sliding distance): the time integral of the horizontal velocity of the foot's
    material point at the centre of its simulated contacts, so rolling about the toe or the
    heel is no slip (the planned slip of the ``knots`` contact model is).
    ``rotation_rad`` is the largest |simulated - planned foot pitch| in the phase.
    """

    foot: str
    start_s: float
    end_s: float
    slip_m: float
    rotation_rad: float

    def to_mapping(self) -> dict:
        """Return the phase as a JSON-ready dict."""
        return {'foot': self.foot, 'start_s': _finite(self.start_s),
                'end_s': _finite(self.end_s), 'slip_m': _finite(self.slip_m),
                'rotation_rad': _finite(self.rotation_rad)}


@dataclass(frozen=True)
class SimReport:
    """
    What a simulated walk did (SPEC 15).

    Attributes
    ----------
    fell : bool
        Whether a fall criterion was met (the simulation stopped there).
    fall_time_s, fall_reason, fall_phase : float, str, str
        When (walk clock), why, and in which phase of the walk (None when it walked).
    walk_duration_s : float
        The plan's duration.
    simulated_until_s : float
        Walk clock of the last simulated sample.
    timestep_s : float
        The simulation step.
    settings : SimSettings
        The servos, soles, ground, body and push played (a dict in the JSON).
    kv_nm_s_per_rad : dict
        The servo damping of each joint (critical unless the settings give one).
    base_x_error_m, base_z_error_m, base_pitch_error_rad : float
        Max |simulated - planned| pelvis x, z and pitch over the walk.
    end_base_error_m : float
        Distance of the simulated pelvis from the planned one (x, z) at the last sample.
    end_pitch_rad, end_speed_m_s : float
        Pelvis pitch and speed (x, z) at the last sample: a robot still tipping when the
        simulation ends shows here.
    max_slip_m, max_foot_rotation_rad : float
        The largest ``slip_m`` and ``rotation_rad`` of ``contacts``.
    contacts : tuple of ContactPhase
        Every planned contact phase of each foot (cut at a fall).
    cop_error_m, cop_rms_error_m, cop_error_time_s : float
        Max and RMS |CoP - planned ZMP| in single support of the walk (samples where the
        ground carries at least MIN_LOAD_FRACTION of the weight). The CoP is where the
        resultant of the simulated contact forces meets the planned support line (the stance
        sole), the line the planned ZMP is taken on; the time of the max.
    exact_zmp_error_m : float
        Max |planned ZMP - exact ZMP| in single support of the walk: the exact ZMP is that of
        the planned motion by MuJoCo inverse dynamics, on the same line (a check of the
        plan's own figure).
    peak_torque_nm : dict
        Max |servo torque| per joint (JOINT_NAMES).
    effort_limit_nm : dict
        The URDF effort limits the servo torques are clipped to.
    saturated_joints : tuple of str
        Joints whose torque reached the limit.
    num_samples : int
        Simulated time steps.

    """

    fell: bool
    fall_time_s: float
    fall_reason: str
    fall_phase: str
    walk_duration_s: float
    simulated_until_s: float
    timestep_s: float
    settings: SimSettings
    kv_nm_s_per_rad: dict
    base_x_error_m: float
    base_z_error_m: float
    base_pitch_error_rad: float
    end_base_error_m: float
    end_pitch_rad: float
    end_speed_m_s: float
    max_slip_m: float
    max_foot_rotation_rad: float
    contacts: tuple
    cop_error_m: float
    cop_rms_error_m: float
    cop_error_time_s: float
    exact_zmp_error_m: float
    peak_torque_nm: dict
    effort_limit_nm: dict
    saturated_joints: tuple
    num_samples: int

    def to_mapping(self) -> dict:
        """Return the report as a JSON-ready dict (non-finite numbers as None)."""
        out = {}
        for name in self.__dataclass_fields__:
            value = getattr(self, name)
            if name == 'contacts':
                value = [c.to_mapping() for c in value]
            elif name == 'settings':
                value = value.to_mapping()
            elif isinstance(value, dict):
                value = {k: _finite(v) for k, v in value.items()}
            elif isinstance(value, tuple):
                value = list(value)
            elif isinstance(value, float):
                value = _finite(value)
            out[name] = value
        return out

    def describe(self) -> str:
        """Return a short human summary (a few lines)."""
        if self.fell:
            head = (f'fell at t = {self.fall_time_s:.3f} s ({self.fall_phase}): '
                    f'{self.fall_reason}')
        else:
            head = f'walked: {self.walk_duration_s:.2f} s without a fall'
        joint = max(self.peak_torque_nm, key=self.peak_torque_nm.get)
        mm = 1000.0
        return '\n'.join([
            head,
            f'base error: x {mm * self.base_x_error_m:.1f} mm, z {mm * self.base_z_error_m:.1f} '
            f'mm, pitch {self.base_pitch_error_rad:.3f} rad; at the end pitch '
            f'{self.end_pitch_rad:+.3f} rad, speed {self.end_speed_m_s:.3f} m/s',
            f'feet in contact: slip {mm * self.max_slip_m:.2f} mm, unplanned rotation '
            f'{self.max_foot_rotation_rad:.3f} rad ({len(self.contacts)} contact phases)',
            f'CoP - planned ZMP (single support): max {mm * self.cop_error_m:.1f} mm (t = '
            f'{math.nan if self.cop_error_time_s is None else self.cop_error_time_s:.3f} s), '
            f'rms {mm * self.cop_rms_error_m:.1f} mm; '
            f'planned - exact ZMP max '
            f'{mm * self.exact_zmp_error_m:.1f} mm',
            f'peak torque {self.peak_torque_nm[joint]:.1f} N m ({joint})'
            + (f'; at the effort limit: {", ".join(self.saturated_joints)}'
               if self.saturated_joints else ''),
            self.settings.describe(self.kv_nm_s_per_rad),
            f'{self.num_samples} samples of {1000.0 * self.timestep_s:g} ms'])


@dataclass(frozen=True, eq=False)
class SimTrace:
    """
    Time series of a simulated walk, one sample every ``TRACE_INTERVAL_S`` (cut at a fall).

    Attributes
    ----------
    t_s : numpy.ndarray
        Walk clock of each sample (the settling is negative).
    cop_x_m : numpy.ndarray
        The measured centre of pressure: where the resultant of the simulated contact forces
        meets the planned support line (as ``SimReport.cop_error_m``); NaN where the ground
        carries less than MIN_LOAD_FRACTION of the weight (no contact).
    pelvis_x_m : numpy.ndarray
        Simulated pelvis (base) x.
    ground_force_z_n : numpy.ndarray
        Vertical force of the ground on the robot (N).

    """

    t_s: np.ndarray
    cop_x_m: np.ndarray
    pelvis_x_m: np.ndarray
    ground_force_z_n: np.ndarray


def build_simulation(plan, settings: SimSettings = SimSettings(),
                     timestep_s=TIMESTEP_S) -> Robot:
    """
    Return the robot with the plan's ground and terrain, servos and simulation options.

    The servos, soles, ground and body are those of ``settings``; the servo damping is set
    (:func:`~.settings.set_damping`) for the plan's initial pose.

    Raises
    ------
    ParameterError
        When the time step is out of range or the plan's legs and feet are not the URDF's.

    """
    if not (math.isfinite(timestep_s) and 0.0 < timestep_s <= MAX_TIMESTEP_S):
        raise ParameterError('timestep_s', timestep_s, f'must be > 0 and <= {MAX_TIMESTEP_S} s')
    spec = robot_spec()
    boxes, floor_z = terrain_boxes(plan)
    add_ground(spec, boxes, floor_z)
    configure(spec, settings)
    add_servos(spec, settings.kp_nm_per_rad, 0.0, settings.armature_kg_m2)
    spec.option.timestep = timestep_s
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    robot = Robot.of(spec.compile())
    check_dimensions(robot.model, plan.params)
    set_damping(robot.model, planned_state(robot, plan.sample(np.zeros(1)))[0][0], JOINT_NAMES,
                settings)
    return robot


def _phase_name(plan, t):
    """Return the phase of the walk at walk time ``t`` in words."""
    if t < 0.0:
        return 'settling before the walk'
    if t > plan.duration_s:
        return 'standing after the walk'
    times = StepTimes.of(plan.params.timing)
    s = int(np.searchsorted(plan.swing_start_s, t, side='right')) - 1
    tau = t - plan.swing_start_s[s]
    foot = FEET[plan.swing_feet[s]]
    if tau <= times.double_support_end_s:
        return f'swing {s + 1} of {plan.num_swings}, {foot} toe-off'
    if tau < times.period_s:
        return f'swing {s + 1} of {plan.num_swings}, {foot} foot in the air'
    return f'swing {s + 1} of {plan.num_swings}, {foot} heel strike'


def _runs(mask):
    """Return (start, stop) index pairs of the runs of True in ``mask``."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1))


def simulate(plan, settings: SimSettings = SimSettings(),
             timestep_s=TIMESTEP_S, settle_s=SETTLE_S, stand_s=STAND_S,
             progress=None) -> SimReport:
    """
    Simulate a plan on the URDF robot and return the :class:`SimReport`.

    The arguments are those of :func:`simulate_with_trace`.
    """
    return simulate_with_trace(plan, settings, timestep_s, settle_s, stand_s, progress)[0]


def simulate_with_trace(plan, settings: SimSettings = SimSettings(),
                        timestep_s=TIMESTEP_S, settle_s=SETTLE_S, stand_s=STAND_S,
                        progress=None) -> tuple:
    """
    Simulate a plan on the URDF robot; return the :class:`SimReport` and the :class:`SimTrace`.

    Parameters
    ----------
    plan : WalkPlan
        The walk (``plan_walk``), from rest.
    settings : SimSettings
        Servos, soles, ground, body and push (default: SPEC 16's robot).
    timestep_s : float
        Simulation time step, at most ``MAX_TIMESTEP_S``.
    settle_s, stand_s : float
        Standing before and after the walk.
    progress : callable, optional
        Called as ``progress(simulated_s, total_s)`` every ``PROGRESS_INTERVAL_S``, and
        with ``simulated_s = 0`` once the model is built, before the first step.

    Returns
    -------
    (SimReport, SimTrace)
        The report and the time series (one sample every ``TRACE_INTERVAL_S``).

    Raises
    ------
    ParameterError
        See :func:`build_simulation`.

    """
    robot = build_simulation(plan, settings, timestep_s)
    m = robot.model
    d = mujoco.MjData(m)
    total_s = settle_s + plan.duration_s + stand_s
    if progress is not None:
        progress(0.0, total_s)
    n = int(round(total_s / timestep_s)) + 1
    t_walk = np.arange(n) * timestep_s - settle_s
    s = plan.sample(t_walk)
    ctrl = servo_controls(s, settings.feedforward)
    hip_z = s.position[:, 7]
    qpos0, _, _ = planned_state(robot, plan.sample(np.zeros(1)))
    d.qpos[:] = qpos0[0]
    mujoco.mj_forward(m, d)

    qpos = np.empty((n, m.nq))
    feet_rot = np.empty((n, 2, 2))
    # Per foot: (omega_y, v_x) of its com-based velocity, and the centre (x, z) of its contacts.
    feet_vel = np.empty((n, 2, 2))
    touch = np.full((n, 2, 2), np.nan)
    centre_z = np.empty(n)
    root = m.body_rootid[robot.foot_body[0]]
    soles = robot.foot_geom
    reaction = np.empty((n, 3))
    torque = np.empty((n, 6))
    feet = robot.foot_body
    base_dof, joint_dof = robot.base_dof, robot.joint_dof
    body_geom = robot.body_geom
    z_adr, pitch_adr = robot.base_qpos[1], robot.base_qpos[2]
    every = max(1, int(round(PROGRESS_INTERVAL_S / timestep_s)))
    reason = None
    airborne_since = None
    pelvis = m.body(PUSH_BODY).id
    k = -1
    for k in range(n):
        d.ctrl[:] = ctrl[k]
        apply_push(d, pelvis, settings, t_walk[k])
        qpos[k] = d.qpos
        mujoco.mj_step(m, d)
        # Kinematics, contacts and forces of mj_step are those of the state before it (t_k).
        feet_rot[k] = d.xmat[feet][:, 0:3:2]
        feet_vel[k] = d.cvel[feet][:, 1:4:2]
        centre_z[k] = d.subtree_com[root, 2]
        reaction[k] = d.qfrc_constraint[base_dof]
        torque[k] = d.qfrc_actuator[joint_dof]
        if d.ncon:
            geoms = d.contact.geom
            touching = body_geom[geoms]
            if touching.any():
                body = m.body(int(m.geom_bodyid[geoms[touching][0]])).name
                reason = f'{body} touched the ground'
            for foot in range(2):
                hit = (geoms == soles[foot]).any(axis=1)
                if hit.any():
                    touch[k, foot] = d.contact.pos[hit][:, 0:3:2].mean(axis=0)
        q = qpos[k]
        grounded = not np.isnan(touch[k, :, 0]).all()
        airborne_since = None if grounded else (k if airborne_since is None else airborne_since)
        if reason is None and airborne_since is not None and \
                (k - airborne_since) * timestep_s > FALL_AIRBORNE_S:
            reason = (f'both feet were off the ground for {1000.0 * FALL_AIRBORNE_S:.0f} ms '
                      f'(a hop)')
        if reason is None and q[z_adr] < hip_z[k] - FALL_DROP_M:
            reason = (f'the pelvis dropped {1000.0 * (hip_z[k] - q[z_adr]):.0f} mm below the '
                      f'planned hip (limit {1000.0 * FALL_DROP_M:.0f} mm)')
        if reason is None and abs(q[pitch_adr]) > FALL_PITCH_RAD:
            reason = f'the pelvis pitched {q[pitch_adr]:+.3f} rad (limit {FALL_PITCH_RAD} rad)'
        if d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number:
            reason = 'the simulation diverged (MuJoCo reset it)'
        if reason is not None:
            break
        if progress is not None and k and k % every == 0:
            progress(k * timestep_s, total_s)
    count = k + 1
    end_speed = float(np.hypot(*d.qvel[robot.base_dof[:2]]))
    # Horizontal velocity of the foot's material point at its contact centre (slip speed):
    # v_x + omega_y (z - z_c), the com-based velocity being about the subtree centre z_c.
    slip_speed = feet_vel[:, :, 1] + feet_vel[:, :, 0] * (touch[:, :, 1] - centre_z[:, None])
    return _report(plan, robot, s, count, qpos[:count], feet_rot[:count],
                   slip_speed[:count] * timestep_s, reaction[:count], torque[:count], reason,
                   (timestep_s, settings, end_speed))


def _exact_zmp_error(plan, s, single, sup):
    """Return max |planned - exact ZMP| over the ``single`` support samples of ``s``."""
    if not single.any():
        return float('nan')
    robot = inverse_robot()
    sub = plan.sample(s.t_s[single])
    reaction = base_reaction(robot, *planned_state(robot, sub))
    exact = zmp_on_support(sup, single, sub.position[:, 6], sub.position[:, 7], reaction)
    return float(np.abs(exact - s.zmp_x_m[single]).max())


def _report(plan, robot, s, count, qpos, feet_rot, slide, reaction, torque, reason, setup):
    """Return the :class:`SimReport` and :class:`SimTrace` of the first ``count`` samples."""
    t_all = s.t_s
    t = t_all[:count]
    points = contact_points(plan, t_all, s.position)
    sup = support(points)
    touching_all = [~np.isnan(lo_x) for lo_x, _, _, _ in points]
    walk_all = (t_all >= 0.0) & (t_all <= plan.duration_s + 1e-12)
    single_all = walk_all & (touching_all[0] ^ touching_all[1])
    exact_error = _exact_zmp_error(plan, s, single_all, sup)
    base = qpos[:, robot.base_qpos]
    plan_pos = s.position[:count]
    walk = (t >= 0.0) & (t <= plan.duration_s + 1e-12)

    def max_abs(values, mask=walk):
        return float(np.abs(values[mask]).max()) if mask.any() else float('nan')

    errors = [max_abs(base[:, i] - plan_pos[:, 6 + i]) for i in range(3)]
    contacts = []
    for foot in range(2):
        sim_p = np.arctan2(feet_rot[:, foot, 1], feet_rot[:, foot, 0])
        rotation = np.abs(sim_p - plan_pos[:, 3 * foot + 2])
        step = np.nan_to_num(slide[:, foot])
        for a, b in _runs(touching_all[foot][:count]):
            drift = np.concatenate([[0.0], np.cumsum(step[a:b])])
            contacts.append(ContactPhase(FEET[foot], float(t[a]), float(t[b - 1]),
                                         float(np.ptp(drift)), float(rotation[a:b].max())))
    contacts.sort(key=lambda c: (c.start_s, c.foot))
    single = single_all[:count]
    cop = zmp_on_support(sup, np.arange(count), base[:, 0], base[:, 1], reaction)
    weight = robot.model.body_subtreemass[0] * -robot.model.opt.gravity[2]
    loaded = single & (reaction[:, 1] > MIN_LOAD_FRACTION * weight)
    cop_error = cop - s.zmp_x_m[:count]
    worst = int(np.argmax(np.where(loaded, np.abs(cop_error), -1.0))) if loaded.any() else None
    limits = robot.effort_limit_nm()
    peaks = np.abs(torque).max(axis=0) if count else np.zeros(6)
    fell = reason is not None
    timestep_s, settings, end_speed = setup
    m = robot.model
    kv = m.actuator_gainprm[[m.actuator(name + '_velocity').id for name in JOINT_NAMES], 0]
    every = max(1, int(round(TRACE_INTERVAL_S / timestep_s)))
    kept = slice(0, count, every)
    trace = SimTrace(t_s=t[kept].copy(),
                     cop_x_m=np.where(reaction[kept, 1] > MIN_LOAD_FRACTION * weight,
                                      cop[kept], np.nan),
                     pelvis_x_m=base[kept, 0].copy(), ground_force_z_n=reaction[kept, 1].copy())
    report = SimReport(
        fell=fell, fall_time_s=float(t[-1]) if fell else None, fall_reason=reason,
        fall_phase=_phase_name(plan, float(t[-1])) if fell else None,
        walk_duration_s=plan.duration_s, simulated_until_s=float(t[-1]),
        timestep_s=timestep_s, settings=settings,
        kv_nm_s_per_rad={name: float(v) for name, v in zip(JOINT_NAMES, kv)},
        base_x_error_m=errors[0], base_z_error_m=errors[1], base_pitch_error_rad=errors[2],
        end_base_error_m=float(np.hypot(*(base[-1, :2] - plan_pos[-1, 6:8]))),
        end_pitch_rad=float(base[-1, 2]), end_speed_m_s=end_speed,
        max_slip_m=max((c.slip_m for c in contacts), default=float('nan')),
        max_foot_rotation_rad=max((c.rotation_rad for c in contacts), default=float('nan')),
        contacts=tuple(contacts), cop_error_m=max_abs(cop_error, loaded),
        cop_rms_error_m=float(np.sqrt(np.mean(cop_error[loaded] ** 2))) if loaded.any()
        else float('nan'),
        cop_error_time_s=float(t[worst]) if worst is not None else None,
        exact_zmp_error_m=exact_error,
        peak_torque_nm={name: float(v) for name, v in zip(JOINT_NAMES, peaks)},
        effort_limit_nm={name: float(v) for name, v in zip(JOINT_NAMES, limits)},
        saturated_joints=tuple(name for name, v, lim in zip(JOINT_NAMES, peaks, limits)
                               if v >= lim - 1e-6),
        num_samples=count)
    return report, trace
