"""
Figures: the paper's Fig. 11 and 12, plots of a whole walk, and an animated stick figure.

``walk_physics.png`` and ``walk_physics_offsets.png`` put the planned ZMP, the exact ZMP of
MuJoCo inverse dynamics and the simulated centre of pressure against the support over time,
for the walk and for the paper's hip offsets (``biped_gait_planner.sim``, imported only there,
so that the rest needs no mujoco). The figures of a 3D walk are :mod:`.figures3d`'s.
"""

from pathlib import Path
import sys

import matplotlib

matplotlib.use('Agg')

from matplotlib.animation import FuncAnimation, PillowWriter  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .figures3d import write_figures_3d  # noqa: E402
from ..core.errors import ParameterError  # noqa: E402
from ..core.legs import JOINT_NAMES, leg_fk  # noqa: E402
from ..core.params import GaitParams, PAPER_SCHEDULE  # noqa: E402
from ..core.phases import StepTimes  # noqa: E402
from ..core.planner import plan_walk  # noqa: E402
from ..core.stability import contact_intervals, contact_points, support  # noqa: E402
from ..core.step import foot_geometry, plan_step  # noqa: E402


class _Written(list):
    """The paths written so far; each one is reported to ``progress`` when it is added."""

    def __init__(self, progress=None):
        super().__init__()
        self._progress = progress

    def append(self, path):
        """Add a path just written and report it."""
        super().append(path)
        if self._progress is not None:
            self._progress(path)


def _step_figures(params: GaitParams, out: Path, paths: _Written):
    """Fig. 11 (a-c) and 12 (a-b): method 2 dotted, method 3 solid, knots starred."""
    plans = {m: plan_step(params.with_overrides({'walk.method': m})) for m in (2, 3)}
    t = np.linspace(0.0, plans[3].duration_s, 1051)
    samples = {m: plan.sample(t) for m, plan in plans.items()}
    knots = plans[3].swing.knots
    times = StepTimes.of(params.timing)
    hip_t = np.array([0.0, times.double_support_end_s, times.period_s])
    d = params.step.length_m
    hip = params.hip
    td, tc = times.double_support_end_s, times.period_s
    figures = [
        ('fig11a_ankle_x', 0, 'x_a [m]', knots.times_s, knots.x_m),
        ('fig11b_ankle_z', 1, 'z_a [m]', knots.times_s, knots.z_m),
        ('fig11c_ankle_pitch', 2, 'theta_a [rad]', knots.pitch_times_s, knots.pitch_rad),
        ('fig12a_hip_x', 3, 'x_h [m]', hip_t,
         [hip.touchdown_offset_m, d - hip.liftoff_offset_m, d + hip.touchdown_offset_m]),
        ('fig12b_hip_z', 4, 'z_h [m]', [0.5 * td, times.single_support_middle_s, tc + 0.5 * td],
         [hip.min_height_m, hip.max_height_m, hip.min_height_m]),
    ]
    for name, col, label, kt, kv in figures:
        fig, ax = plt.subplots(figsize=(6, 3.6))
        ax.plot(t, samples[2][:, col, 0], ':', color='tab:blue', label='method 2 (cubic Hermite)')
        ax.plot(t, samples[3][:, col, 0], '-', color='tab:red', label='method 3 (cubic spline)')
        ax.plot(kt, kv, '*', color='k', markersize=10, label='knots')
        ax.set_xlabel('t [s]')
        ax.set_ylabel(label)
        ax.set_title(f'{name.split("_")[0].replace("fig", "Fig. ")}: {label} '
                     f'(contact {params.walk.contact}, boundary {params.walk.boundary})')
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        path = out / f'{name}.png'
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)


def _walk_figures(params: GaitParams, out: Path, paths: _Written):
    plan = plan_walk(params)
    t = plan.grid(200.0)
    s = plan.sample(t)
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for ax, col, label in zip(axes, (0, 1, 2), ('x [m]', 'z [m]', 'pitch [rad]')):
        ax.plot(t, s.position[:, col], label=f'left ankle {label.split()[0]}')
        ax.plot(t, s.position[:, 3 + col], label=f'right ankle {label.split()[0]}')
        if col < 2:
            ax.plot(t, s.position[:, 6 + col], 'k--', label=f'hip {label.split()[0]}')
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc='upper left')
    axes[-1].set_xlabel('t [s]')
    axes[0].set_title(f'Walk of {plan.num_steps} steps (method {params.walk.method}, '
                      f'contact {params.walk.contact}, terrain {params.terrain.type})')
    fig.tight_layout()
    fig.savefig(out / 'walk_channels.png', dpi=110)
    paths.append(out / 'walk_channels.png')
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(8, 4))
    for i, name in enumerate(JOINT_NAMES):
        ax.plot(t, s.joint_position[:, i], '-' if name.startswith('left') else '--', label=name)
    ax.set_xlabel('t [s]')
    ax.set_ylabel('joint angle [rad]')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    ax.set_title('Joint angles by inverse kinematics')
    fig.tight_layout()
    fig.savefig(out / 'walk_joints.png', dpi=110)
    paths.append(out / 'walk_joints.png')
    plt.close(fig)

    (lo_l, hi_l), (lo_r, hi_r) = contact_intervals(plan, s)
    lo, hi = np.fmin(lo_l, lo_r), np.fmax(hi_l, hi_r)
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.fill_between(t, lo, hi, color='tab:green', alpha=0.3, label='support interval')
    ax.plot(t, s.zmp_x_m, 'k', label=f'ZMP x ({params.zmp.model} model)')
    ax.plot(t, s.position[:, 6], 'k:', label='hip x')
    ax.set_xlabel('t [s]')
    ax.set_ylabel('x [m]')
    ax.set_title(f'ZMP: single-support margin {1000 * plan.stability.margin_m:.1f} mm '
                 f'(x_sd {plan.stability.liftoff_offset_m:.3f}, '
                 f'x_ed {plan.stability.touchdown_offset_m:.3f} m)')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / 'walk_zmp.png', dpi=110)
    paths.append(out / 'walk_zmp.png')
    plt.close(fig)
    paths.append(_animation(plan, out / 'walk.gif'))


def _animation(plan, path: Path, fps: int = 20):
    """Write an animated stick figure of the walk (GIF)."""
    t = np.arange(0.0, plan.duration_s + 1e-9, 1.0 / fps)
    s = plan.sample(t)
    leg, g = plan.params.leg, foot_geometry(plan.params)
    fig, ax = plt.subplots(figsize=(8, 3.2))
    x_min = s.position[:, [0, 3, 6]].min() - 0.2
    x_max = s.position[:, [0, 3, 6]].max() + 0.2
    ground_x = np.linspace(x_min, x_max, 400)
    ax.plot(ground_x, plan.ground.height(ground_x), color='saddlebrown')
    for x0, x1, h in plan.ground.boxes():
        ax.fill([x0, x1, x1, x0], [0, 0, h, h], color='gray', alpha=0.6)
    ax.set_xlim(x_min, x_max)
    ax.set_ylim(-0.05, s.position[:, 7].max() + 0.15)
    ax.set_aspect('equal')
    lines = [ax.plot([], [], '-o', color=c, lw=2, ms=3)[0] for c in ('tab:blue', 'tab:red')]
    trunk, = ax.plot([], [], 'k-', lw=3)
    title = ax.set_title('')

    def draw(i):
        hx, hz = s.position[i, 6], s.position[i, 7]
        for side, line in enumerate(lines):
            a, k, an = s.joint_position[i, 3 * side:3 * side + 3]
            knee, ankle, p = leg_fk(a, k, an, hx, hz, leg.thigh_length_m, leg.shank_length_m)
            heel, toe = g.heel(*ankle, p), g.toe(*ankle, p)
            line.set_data([hx, knee[0], ankle[0], heel[0], toe[0], ankle[0]],
                          [hz, knee[1], ankle[1], heel[1], toe[1], ankle[1]])
        trunk.set_data([hx, hx], [hz, hz + 0.3])
        title.set_text(f't = {t[i]:.2f} s')
        return lines + [trunk, title]

    anim = FuncAnimation(fig, draw, frames=len(t), blit=False)
    anim.save(path, writer=PillowWriter(fps=fps))
    plt.close(fig)
    return path


#: The physics figures: file, overrides of the given parameters, and the walk in words.
PHYSICS_FIGURES = (
    ('walk_physics', {}, 'the walk'),
    ('walk_physics_offsets', {'hip.mode': 'offsets', 'walk.allow_infeasible': True},
     "the paper's hip offsets"),
)


#: The simulated pelvis this far from the planned hip x is marked (the physics tests' bound).
OFF_PLAN_M = 0.03


def physics_series(plan, rate_hz: float = 1000.0) -> dict:
    """
    Return the series of a physics figure of ``plan`` (needs mujoco).

    Over the simulated time (settling, walk, standing, on the walk's clock): the support's
    rear and front x, the planned ZMP, the exact ZMP of MuJoCo inverse dynamics on the support
    line, and their signed distances to the nearer support end (positive inside), on a
    ``rate_hz`` grid; the simulated CoP and pelvis x (``SimTrace``) and the ``SimReport``; the
    first walk time without ground contact for ``FALL_AIRBORNE_S`` and the first with the
    pelvis ``OFF_PLAN_M`` off the planned hip x (None when never).
    """
    from ..sim.inverse import exact_zmp_on_support
    from ..sim.simulate import FALL_AIRBORNE_S, SETTLE_S, simulate_with_trace, STAND_S
    report, trace = simulate_with_trace(plan)
    n = int(round((SETTLE_S + plan.duration_s + STAND_S) * rate_hz)) + 1
    t = np.linspace(-SETTLE_S, plan.duration_s + STAND_S, n)
    s = plan.sample(t)
    sup = support(contact_points(plan, t, s.position))
    exact = exact_zmp_on_support(plan, t)
    walk = (t >= 0.0) & (t <= plan.duration_s + 1e-9)
    planned_d, exact_d = sup.distance(s.zmp_x_m), sup.distance(exact)
    return {'t_s': t, 'rear_x_m': sup.rear_x_m, 'front_x_m': sup.front_x_m,
            'zmp_x_m': s.zmp_x_m, 'exact_zmp_x_m': exact, 'hip_x_m': s.position[:, 6],
            'zmp_distance_m': planned_d, 'exact_zmp_distance_m': exact_d,
            'max_outside_m': float(max(0.0, -planned_d[walk].min())),
            'exact_max_outside_m': float(max(0.0, -exact_d[walk].min())),
            'trace': trace, 'report': report,
            'airborne_s': _first(trace.t_s, _lasting((trace.t_s > 0.0) & np.isnan(
                trace.cop_x_m), trace.t_s, FALL_AIRBORNE_S)),
            'off_plan_s': _first(trace.t_s, np.abs(trace.pelvis_x_m - plan.sample(
                trace.t_s).position[:, 6]) > OFF_PLAN_M)}


def _lasting(mask, t, seconds):
    """Return ``mask`` where it starts a run that holds for at least ``seconds``."""
    out = np.zeros(len(mask), dtype=bool)
    start = None
    for i, hit in enumerate(np.append(mask, False)):
        if hit and start is None:
            start = i
        elif not hit and start is not None:
            if t[i - 1] - t[start] >= seconds - 1e-9:
                out[start] = True
            start = None
    return out


def _first(t, mask):
    """Return the first ``t`` where ``mask`` holds, or None."""
    hits = np.flatnonzero(mask)
    return float(t[hits[0]]) if len(hits) else None


def _physics_figure(params: GaitParams, what: str, path: Path):
    """Write one physics figure: the support band, ZMPs and CoP; the ZMP's distance to it."""
    plan = plan_walk(params)
    d = physics_series(plan)
    t, trace, report = d['t_s'], d['trace'], d['report']
    mm = 1000.0
    gate = params.zmp.min_margin_m
    fig, (ax, ax_d) = plt.subplots(2, 1, figsize=(9, 7), sharex=True,
                                   gridspec_kw={'height_ratios': [3, 2]})
    ax.fill_between(t, d['rear_x_m'], d['front_x_m'], color='tab:green', alpha=0.3, lw=0,
                    label='support [rear, front] (planned contacts)')
    ax.plot(t, d['zmp_x_m'], 'k-', lw=1.2, label=f'planned ZMP ({params.zmp.model} model)')
    ax.plot(t, d['exact_zmp_x_m'], '--', color='tab:red', lw=1.0,
            label='exact ZMP (MuJoCo inverse dynamics)')
    ax.plot(trace.t_s, trace.cop_x_m, '-', color='tab:blue', lw=0.8, alpha=0.8,
            label='simulated CoP (MuJoCo contact forces)')
    ax.plot(t, d['hip_x_m'], ':', color='0.4', lw=1.0, label='planned hip x')
    ax.plot(trace.t_s, trace.pelvis_x_m, ':', color='tab:purple', lw=1.0,
            label='simulated pelvis x')
    ax.set_ylabel('x [m]')
    ax.grid(True, alpha=0.3)
    walked = (f'fell at t = {report.fall_time_s:.2f} s' if report.fell
              else f'walked {report.walk_duration_s:.2f} s without a fall')
    hip = params.hip
    offsets = (f' (x_sd {hip.liftoff_offset_m:.3f}, x_ed {hip.touchdown_offset_m:.3f} m)'
               if hip.mode == 'offsets' else '')
    ax.set_title(f'{what[0].upper()}{what[1:]}: {plan.num_steps} steps, hip.mode {hip.mode}'
                 f'{offsets}, terrain {params.terrain.type}\nMuJoCo: {walked}', fontsize=10)

    ax_d.axhspan(min(gate, 0.0) * mm, max(gate, 0.0) * mm, color='tab:orange', alpha=0.15,
                 lw=0)
    ax_d.axhline(0.0, color='k', lw=0.8)
    ax_d.axhline(gate * mm, color='tab:orange', ls='--', lw=1.0,
                 label=f'zmp.min_margin_m ({gate * mm:g} mm)')
    ax_d.plot(t, mm * d['zmp_distance_m'], 'k-', lw=1.2,
              label=f'planned ZMP (max {mm * d["max_outside_m"]:.1f} mm outside)')
    ax_d.plot(t, mm * d['exact_zmp_distance_m'], '--', color='tab:red', lw=1.0,
              label=f'exact ZMP (max {mm * d["exact_max_outside_m"]:.1f} mm outside)')
    both = mm * np.concatenate([d['zmp_distance_m'], d['exact_zmp_distance_m']])
    low = min(np.nanmin(both), -2.0 * abs(gate) * mm)
    high = np.nanmax(both)
    pad = 0.08 * (high - low)
    ax_d.set_ylim(low - pad, high + pad)
    ax_d.set_ylabel('distance to the nearer\nsupport end [mm] (+ inside)')
    ax_d.set_xlabel('t [s] (walk clock: settling before 0, standing after '
                    f'{plan.duration_s:.2f} s)')
    ax_d.grid(True, alpha=0.3)
    events = (('airborne_s', 'no ground contact from t = {:.2f} s', '-.'),
              ('off_plan_s', f'pelvis {mm * OFF_PLAN_M:.0f} mm off the planned hip x from '
               't = {:.2f} s', (0, (1, 1))))
    for key, label, style in events:
        if d[key] is not None and (not report.fell or d[key] < report.fall_time_s):
            for a in (ax, ax_d):
                a.axvline(d[key], color='0.3', ls=style, lw=1.2,
                          label=label.format(d[key]) if a is ax else None)
    if report.fell:
        for a in (ax, ax_d):
            a.axvline(report.fall_time_s, color='tab:red', lw=1.5, alpha=0.7,
                      label=f'fall: t = {report.fall_time_s:.2f} s' if a is ax else None)
        ax.annotate(report.fall_reason, (report.fall_time_s, 0.03),
                    xycoords=('data', 'axes fraction'), xytext=(-4, 0),
                    textcoords='offset points', ha='right', fontsize=7, color='tab:red')
    ax.legend(fontsize=7, loc='upper left')
    ax_d.legend(fontsize=7, loc='upper left', ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _physics_figures(params: GaitParams, out: Path, paths: _Written):
    """Write the physics figures; without mujoco, or for a robot not the URDF's, warn."""
    try:
        for name, overrides, what in PHYSICS_FIGURES:
            paths.append(_physics_figure(params.with_overrides(overrides), what,
                                         out / f'{name}.png'))
    except (ImportError, ParameterError) as exc:
        print(f'biped_gait: warning: no physics figures ({exc})', file=sys.stderr)


def write_figures(params: GaitParams, out_dir, progress=None) -> list:
    """
    Write every figure into ``out_dir`` (created); return the paths.

    ``progress(path)`` is called as soon as each file is written (the figures take a minute).
    The paper's figures, the walk plots and the physics figures are of the paper's sagittal
    walk (``walk.lateral`` off, the paper's contact schedule: :data:`PAPER_SCHEDULE`), the 3D
    figures (:mod:`.figures3d`) of the walk in 3D, whatever ``walk.lateral`` says.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = _Written(progress)
    sagittal = params.with_overrides({'walk.lateral': False, **PAPER_SCHEDULE})
    for write in (_step_figures, _walk_figures):
        write(sagittal, out, paths)
    write_figures_3d(params, out, paths)
    _physics_figures(sagittal, out, paths)
    return list(paths)
