"""
The simulated robot as a user's robot has it: servos, soles, ground, body and a push (SPEC 16).

One :class:`SimSettings` goes from the command line (``biped_gait simulate --kp ...``) or a
robustness cell (:mod:`.robustness`) to the builders of :mod:`.simulate` and
:mod:`.simulate3d`, which call :func:`configure` on the spec, :func:`set_damping` on the
compiled model and :func:`apply_push` before every time step.

The defaults (SPEC 16) are servos of kp 2000 N m/rad with critical damping and a rotor inertia
of 0.01 kg m^2, soles of sliding friction 1 and torsional friction 0.02 m (rubber at mu 1 on a
toe or heel edge; flat, a 16 x 8 cm sole would give 0.048 m) on MuJoCo contacts of ``condim``
4 (sliding and torsion; no rolling friction, which would resist the planned roll over the toe
and the heel). Critical damping of joint j is ``kv_j = 2 sqrt(kp I_j)``, ``I_j`` the joint's
effective inertia: the diagonal entry of MuJoCo's joint-space inertia matrix (``mj_fullM``)
at the plan's initial pose, that is the inertia of everything below the joint about its axis
plus the rotor inertia (armature). The sagittal robot has no yaw: its torsion changes nothing.
"""

from dataclasses import asdict, dataclass, replace
import math
from typing import Optional, Sequence

import mujoco
import numpy as np

from .model import ARMATURE_KG_M2, FOOT_BODIES
from ..core.errors import ParameterError

#: Servo stiffness of every joint (N m per rad).
KP_NM_PER_RAD = 2000.0
#: Torsional friction of the soles (m): the torque limit per unit normal force of a contact.
SOLE_TORSION_M = 0.02
#: Sliding friction of the ground and the soles.
FRICTION = 1.0
#: MuJoCo contact dimension of the soles: normal, two sliding directions, torsion.
SOLE_CONDIM = 4
#: The pelvis body, where a push acts (at its centre of mass).
PUSH_BODY = 'pelvis'


def _positive(option: str, value: float) -> None:
    """Raise the ParameterError naming ``option`` unless ``value`` is finite and > 0."""
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
        raise ParameterError(option, value, 'must be a finite number > 0')


@dataclass(frozen=True)
class Push:
    """
    A horizontal force on the pelvis (at its centre of mass), on the walk's clock.

    ``force_x_n`` (forward) and ``force_y_n`` (left) act from ``start_s`` for ``duration_s``
    (the window ``[start_s, start_s + duration_s)``).
    """

    force_x_n: float
    force_y_n: float
    start_s: float
    duration_s: float

    def __post_init__(self):
        """Check the numbers (ParameterError naming ``--push``)."""
        values = (self.force_x_n, self.force_y_n, self.start_s, self.duration_s)
        if not all(math.isfinite(v) for v in values):
            raise ParameterError('--push', list(values), 'must be four finite numbers')
        if self.duration_s <= 0.0:
            raise ParameterError('--push', list(values), 'DURATION must be > 0 s')

    def force_n(self, t_s: float) -> tuple:
        """Return the force (x, y) in N at walk time ``t_s`` (zero outside the window)."""
        if self.start_s <= t_s < self.start_s + self.duration_s:
            return (self.force_x_n, self.force_y_n)
        return (0.0, 0.0)


@dataclass(frozen=True)
class SimSettings:
    """
    The simulated robot's servos, soles, ground and disturbances.

    Attributes
    ----------
    kp_nm_per_rad : float
        Servo stiffness of every joint (``--kp``).
    kv_nm_s_per_rad : float or None
        Servo damping of every joint (``--kv``); None: critical damping per joint,
        ``2 sqrt(kp I_j)`` (see the module docstring).
    armature_kg_m2 : float
        Rotor inertia of every joint's servo.
    torsion_m : float
        Torsional friction of the soles (``--torsion``).
    friction : float
        Sliding friction of the ground and the soles (``--friction``).
    mass_scale : float
        Every body's mass and inertia times this (the plan keeps the URDF's).
    pelvis_com_offset_m : tuple of float
        The pelvis centre of mass moved by (x, y) in the pelvis frame (the plan's stays).
    push : Push or None
        A force on the pelvis (``--push``).
    feedforward : bool
        Feed the planned joint efforts (``Samples.joint_effort``) forward to the servos:
        kp (q_plan - q) + kv (v_plan - v) + effort_plan (``--no-feedforward``: off).

    """

    kp_nm_per_rad: float = KP_NM_PER_RAD
    kv_nm_s_per_rad: Optional[float] = None
    armature_kg_m2: float = ARMATURE_KG_M2
    torsion_m: float = SOLE_TORSION_M
    friction: float = FRICTION
    mass_scale: float = 1.0
    pelvis_com_offset_m: tuple = (0.0, 0.0)
    push: Optional[Push] = None
    feedforward: bool = True

    def __post_init__(self):
        """Check every value; a bad one is a ParameterError naming its option."""
        _positive('--kp', self.kp_nm_per_rad)
        if self.kv_nm_s_per_rad is not None:
            _positive('--kv', self.kv_nm_s_per_rad)
        _positive('armature_kg_m2', self.armature_kg_m2)
        _positive('--torsion', self.torsion_m)
        _positive('--friction', self.friction)
        _positive('mass_scale', self.mass_scale)
        offset = tuple(float(v) for v in self.pelvis_com_offset_m)
        if len(offset) != 2 or not all(math.isfinite(v) for v in offset):
            raise ParameterError('pelvis_com_offset_m', self.pelvis_com_offset_m,
                                 'must be two finite numbers (x, y)')
        object.__setattr__(self, 'pelvis_com_offset_m', offset)

    def but(self, **changes) -> 'SimSettings':
        """Return a copy with ``changes`` (field names) applied."""
        return replace(self, **changes)

    def describe(self, kv_nm_s_per_rad: dict) -> str:
        """Return one line: servo gains (``kv_nm_s_per_rad``: per joint), soles, changes."""
        kv = list(kv_nm_s_per_rad.values())
        damping = 'critical' if self.kv_nm_s_per_rad is None else 'given'
        text = (f'servos kp {self.kp_nm_per_rad:g} N m/rad, kv {min(kv):.1f}-{max(kv):.1f} '
                f'N m s/rad ({damping}), rotor {self.armature_kg_m2:g} kg m^2; soles friction '
                f'{self.friction:g}, torsion {self.torsion_m:g} m; feedforward '
                f'{"on" if self.feedforward else "off"}')
        if self.mass_scale != 1.0:
            text += f'; masses x{self.mass_scale:g}'
        if any(self.pelvis_com_offset_m):
            x, y = (1000.0 * v for v in self.pelvis_com_offset_m)
            text += f'; pelvis CoM moved {x:+g} mm x, {y:+g} mm y'
        if self.push is not None:
            p = self.push
            text += (f'; push ({p.force_x_n:g}, {p.force_y_n:g}) N at t = {p.start_s:g} s for '
                     f'{p.duration_s:g} s')
        return text

    def to_mapping(self) -> dict:
        """Return the settings as a JSON-ready dict (``push`` a dict or None)."""
        out = asdict(self)
        out['pelvis_com_offset_m'] = list(self.pelvis_com_offset_m)
        return out


def configure(spec: mujoco.MjSpec, settings: SimSettings) -> None:
    """
    Give a robot spec (with its ground, before compiling) the body, sole and ground settings.

    Every body's mass and inertia is scaled by ``mass_scale``, the pelvis centre of mass moved
    by ``pelvis_com_offset_m``; the soles get ``condim`` SOLE_CONDIM with (friction, torsion,
    their rolling friction) and the ground geoms (the world body's) the sliding friction with
    neither torsion nor rolling, so that MuJoCo's per-component maximum is the soles' values.
    The servos' rotor inertia and gains are set by :func:`~.model.add_servos` and
    :func:`set_damping`.
    """
    for body in spec.bodies:
        if body.explicitinertial and settings.mass_scale != 1.0:
            body.mass = body.mass * settings.mass_scale
            body.fullinertia = np.asarray(body.fullinertia) * settings.mass_scale
    pelvis = spec.body(PUSH_BODY)
    pelvis.ipos = np.asarray(pelvis.ipos) + [*settings.pelvis_com_offset_m, 0.0]
    for name in FOOT_BODIES:
        for geom in spec.body(name).geoms:
            geom.condim = SOLE_CONDIM
            geom.friction = [settings.friction, settings.torsion_m, geom.friction[2]]
    for geom in spec.worldbody.geoms:
        geom.friction = [settings.friction, 0.0, 0.0]


def set_damping(model: mujoco.MjModel, qpos0: np.ndarray, joints: Sequence[str],
                settings: SimSettings) -> np.ndarray:
    """
    Set the gain of each ``<joint>_velocity`` servo of a compiled model; return them (N m s/rad).

    ``settings.kv_nm_s_per_rad`` when given, else critical damping ``2 sqrt(kp I_j)`` with
    ``I_j`` the diagonal of the joint-space inertia matrix at ``qpos0`` (rotor included).
    """
    if settings.kv_nm_s_per_rad is not None:
        kv = np.full(len(joints), float(settings.kv_nm_s_per_rad))
    else:
        data = mujoco.MjData(model)
        data.qpos[:] = qpos0
        mujoco.mj_forward(model, data)
        inertia = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, inertia)
        dofs = [int(model.joint(name).dofadr[0]) for name in joints]
        kv = 2.0 * np.sqrt(settings.kp_nm_per_rad * inertia[dofs, dofs])
    for name, gain in zip(joints, kv):
        act = model.actuator(name + '_velocity').id
        model.actuator_gainprm[act, 0] = gain
        model.actuator_biasprm[act, 2] = -gain
    return kv


def apply_push(data: mujoco.MjData, body: int, settings: SimSettings, t_s: float) -> None:
    """Set the push's force on ``body`` (``xfrc_applied``) for the step at walk time ``t_s``."""
    if settings.push is not None:
        data.xfrc_applied[body, 0:2] = settings.push.force_n(t_s)


#: The robot of the second release (``--kp 5000 --kv 60 --torsion 0.06``): stiffer servos and
#: soles that hardly turn. The default 3D walk hops off the ground at 3.5 s on SPEC 16's robot
#: (kp 2000; torsion 0.02 or 0.04 m) without feedforward efforts: the tests of the planner's 3D
#: walks play on this one.
SECOND_RELEASE = SimSettings(kp_nm_per_rad=5000.0, kv_nm_s_per_rad=60.0, torsion_m=0.06)
