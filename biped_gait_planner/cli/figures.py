"""Figures: the paper's Fig. 11 and 12, plots of a whole walk, and an animated stick figure."""

from pathlib import Path

import matplotlib

matplotlib.use('Agg')

from matplotlib.animation import FuncAnimation, PillowWriter  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..core.legs import JOINT_NAMES, leg_fk  # noqa: E402
from ..core.params import GaitParams  # noqa: E402
from ..core.stability import contact_intervals  # noqa: E402
from ..core.step import foot_geometry, plan_step  # noqa: E402
from ..core.walk import plan_walk  # noqa: E402


def _step_figures(params: GaitParams, out: Path):
    """Fig. 11 (a-c) and 12 (a-b): method 2 dotted, method 3 solid, knots starred."""
    plans = {m: plan_step(params.with_overrides({'walk.method': m})) for m in (2, 3)}
    t = np.linspace(0.0, plans[3].duration_s, 1051)
    samples = {m: plan.sample(t) for m, plan in plans.items()}
    knots = plans[3].swing.knots
    hip_t = np.array([0.0, params.timing.double_support_s, params.timing.step_period_s])
    d = params.step.length_m
    hip = params.hip
    td, tc = params.timing.double_support_s, params.timing.step_period_s
    figures = [
        ('fig11a_ankle_x', 0, 'x_a [m]', knots.times_s, knots.x_m),
        ('fig11b_ankle_z', 1, 'z_a [m]', knots.times_s, knots.z_m),
        ('fig11c_ankle_pitch', 2, 'theta_a [rad]', knots.pitch_times_s, knots.pitch_rad),
        ('fig12a_hip_x', 3, 'x_h [m]', hip_t,
         [hip.touchdown_offset_m, d - hip.liftoff_offset_m, d + hip.touchdown_offset_m]),
        ('fig12b_hip_z', 4, 'z_h [m]', [0.5 * td, 0.5 * (tc + td), tc + 0.5 * td],
         [hip.min_height_m, hip.max_height_m, hip.min_height_m]),
    ]
    paths = []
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
    return paths


def _walk_figures(params: GaitParams, out: Path):
    plan = plan_walk(params)
    t = plan.grid(200.0)
    s = plan.sample(t)
    paths = []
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
    paths.append(out / 'walk_channels.png')
    fig.savefig(paths[-1], dpi=110)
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
    paths.append(out / 'walk_joints.png')
    fig.savefig(paths[-1], dpi=110)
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
    paths.append(out / 'walk_zmp.png')
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    paths.append(_animation(plan, out / 'walk.gif'))
    return paths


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


def write_figures(params: GaitParams, out_dir) -> list:
    """Write every figure into ``out_dir`` (created); return the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return _step_figures(params, out) + _walk_figures(params, out)
