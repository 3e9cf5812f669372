"""
Figures of a 3D walk (issue 15, ``walk.lateral``): top view, hip y over time, front view.

``<name>_top.png``: the footprints (every rest of a foot: its sole from heel to toe,
``foot.width_m`` wide), the support polygon at a few instants of single and double support
(the convex hull of the sole corners in contact, built as the planner's feasibility check
builds it: :func:`~..core.stability.contact_points`, ``foot.width_m / 2`` to either side),
and the planned ZMP (x, y) and hip (x, y) paths. ``<name>_hip_y.png``: the hip y, the lateral
ZMP and the lateral support (:func:`~..core.lateral.lateral_support`) over time.
``<name>_front.gif``: the walk seen from the front (y-z), legs from the planned joints.
The walks are planned with ``walk.lateral`` on, whatever its default.
"""

import math
from pathlib import Path
import sys

import matplotlib

matplotlib.use('Agg')

from matplotlib.animation import FuncAnimation, PillowWriter  # noqa: E402
from matplotlib.patches import Polygon, Rectangle  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.spatial import ConvexHull  # noqa: E402

from ..core.errors import ParameterError, PlanningError  # noqa: E402
from ..core.lateral import columns_of, lateral_support, sole_corners  # noqa: E402
from ..core.legs3d import FEET, KINDS  # noqa: E402
from ..core.planner import plan_walk  # noqa: E402
from ..core.stability import contact_points  # noqa: E402
from ..core.step import foot_geometry  # noqa: E402
from ..core.velocity import commands_at_steps  # noqa: E402
from ..core.walk import Samples, WalkPlan  # noqa: E402

#: The 3D walks drawn: file prefix, overrides of the given parameters, the walk in words,
#: and optionally its goal (x, y[, yaw]) (else ``walk.num_steps`` steps ahead) or a velocity
#: walk's schedule (``{'cmd_vel': ((t, vx, vy, wz), ...)}``, as ``--cmd-vel``).
WALKS_3D = (
    ('walk3d', {}, 'the walk'),
    ('walk3d_stairs', {'terrain.type': 'stairs', 'terrain.stair_height_m': 0.04,
                       'terrain.num_stairs': 4}, 'stairs of 4 x 4 cm'),
    ('walk3d_side', {}, 'a walk 1 m ahead and 0.3 m to the left', (1.0, 0.3)),
    ('walk3d_turn', {}, 'a walk 1 m ahead and 0.5 m left, then a quarter turn',
     (1.0, 0.5, 0.5 * math.pi)),
    ('walk3d_arc', {}, 'a velocity walk: 0.15 m/s turning at 0.3 rad/s for 5 s',
     {'cmd_vel': ((0.0, 0.15, 0.0, 0.3), (5.0, 0.0, 0.0, 0.0))}),
)
#: The swings whose single support (its middle) and double support (the middle of its
#: toe-off) the top view shows as support polygons (and, in a walk that turns, the first
#: TURN_POLYGON_SWINGS of its turn).
POLYGON_SWINGS = (0, 1, 2)
TURN_POLYGON_SWINGS = 3
#: The sample rate of the paths and series drawn.
RATE_HZ = 200.0
FOOT_COLORS = ('tab:blue', 'tab:red')
SUPPORT_COLORS = {'single': 'tab:green', 'double': 'tab:orange'}


def footprints(plan) -> list:
    """
    Return every rest of a foot: (foot, heel_x, toe_x, centre y, yaw), foot 0 left, 1 right.

    A foot rests at the start and after each of its swings (heel strike over, flat); heel and
    toe are along its heading ``yaw`` (the sole turns about the ankle).
    """
    end = plan.step_times.end_s
    rests = [(f, 0.0) for f in range(2)] + [
        (f, min(t0 + end, plan.duration_s)) for f, t0 in zip(plan.swing_feet, plan.swing_start_s)]
    pos = plan.sample_cartesian(np.array([t for _, t in rests]))[0]
    g, col = foot_geometry(plan.params), columns_of(plan.channels)
    out = []
    for row, (f, _) in zip(pos, rests):
        x, z, p = row[3 * f:3 * f + 3]
        out.append((f, float(g.heel(x, z, p)[0]), float(g.toe(x, z, p)[0]),
                    float(row[col[f'{FEET[f]}_ankle_y']]), float(row[col[f'{FEET[f]}_foot_yaw']])))
    return out


def support_polygon(plan, t_s) -> np.ndarray:
    """Return the support polygon's corners (k, 2) in (x, y) at ``t_s``, counter-clockwise."""
    t = np.array([float(t_s)])
    pos = plan.sample_cartesian(t)[0]
    corners = sole_corners(plan, contact_points(plan, t, pos), pos)[0]
    corners = corners[~np.isnan(corners[:, 0])]
    return corners[ConvexHull(corners).vertices]


def polygon_instants(plan) -> list:
    """Return the (kind, t_s) of the top view's support polygons (kind: single or double)."""
    times = plan.step_times
    td, tc = times.double_support_end_s, times.period_s
    phases = (('double', 0.5 * td), ('single', 0.5 * (td + tc)))
    turning = [s for s in range(plan.num_swings) if plan.footholds[
        min(s + 2, len(plan.footholds) - 1)].yaw_rad][:TURN_POLYGON_SWINGS]
    return [(kind, float(plan.swing_start_s[s] + dt)) for s in POLYGON_SWINGS + tuple(turning)
            if s < plan.num_swings for kind, dt in phases]


def _stair_edges(ax, plan, x_lo, x_hi):
    x = np.linspace(x_lo, x_hi, 2001)
    h = plan.ground.height(x)
    for i in np.flatnonzero(np.diff(h)):
        ax.axvline(0.5 * (x[i] + x[i + 1]), color='0.6', lw=0.8, ls='-.')


def top_view(plan, what: str):
    """Return the top view (a Figure): footprints, support polygons, ZMP and hip paths."""
    t = plan.grid(RATE_HZ)
    s = plan.sample(t)
    col = columns_of(plan.channels)
    w = plan.params.foot.width_m
    prints = footprints(plan)
    # Taller for a walk that leaves the x axis (a walk along x: 12 x 3.3 in)
    spread = max(np.ptp([p[3] for p in prints]) - plan.params.leg.hip_width_m, 0.0) / max(
        np.ptp([p[1] for p in prints]), 0.5)
    fig, ax = plt.subplots(figsize=(12, float(np.clip(3.3 + 10.0 * spread, 3.3, 8.0))))
    heel_m = plan.params.foot.heel_length_m
    for f, heel, toe, y, yaw in prints:
        first = not any(p.get_gid() == f'footprint {FEET[f]}' for p in ax.patches)
        ax.add_patch(Rectangle((heel, y - 0.5 * w), toe - heel, w, angle=math.degrees(yaw),
                               rotation_point=(heel + heel_m, y), fill=False,
                               ec=FOOT_COLORS[f], lw=1.3, gid=f'footprint {FEET[f]}',
                               label=f'{FEET[f]} footprints' if first else None))
    for kind, tk in polygon_instants(plan):
        color = SUPPORT_COLORS[kind]
        first = not any(p.get_gid().startswith(f'support {kind}') for p in ax.patches)
        ax.add_patch(Polygon(support_polygon(plan, tk), closed=True, fc=color, ec=color,
                             alpha=0.35, gid=f'support {kind} {tk!r}',
                             label=f'{kind} support polygon' if first else None))
        z = plan.at_time(tk)
        ax.plot(z.zmp_x_m, z.zmp_y_m, 'o', color=color, mec='k', ms=5)
        ax.annotate(f'{tk:.2f} s', (z.zmp_x_m[0], z.zmp_y_m[0]), xytext=(3, 3),
                    textcoords='offset points', fontsize=6)
    ax.plot(s.zmp_x_m, s.zmp_y_m, 'k-', lw=1.1, gid='zmp', label='planned ZMP (x, y)')
    ax.plot(s.position[:, col['hip_x']], s.position[:, col['hip_y']], '--',
            color='tab:purple', lw=1.1, gid='hip', label='hip (x, y)')
    x_lo = min(p[1] for p in prints) - 0.05 - (0.05 if plan.footholds[-1].yaw_rad else 0.0)
    x_hi = max(p[2] for p in prints) + 0.05 + (0.05 if plan.footholds[-1].yaw_rad else 0.0)
    _stair_edges(ax, plan, x_lo, x_hi)
    ax.set_xlim(x_lo, x_hi)
    ax.set_aspect('equal')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    summary = plan.summary
    ax.set_title(f'{what[0].upper()}{what[1:]} in 3D, top view: {plan.num_steps} steps, '
                 f'{len(prints)} footprints; lateral ZMP margin '
                 f'{1000 * summary["lateral_margin_m"]:.1f} mm (single support); dots: ZMP '
                 f"at the polygons' instants", fontsize=9)
    ax.grid(True, alpha=0.3)
    y = [p[3] for p in prints]
    reach = 1.5 * w if plan.footholds[-1].yaw_rad else w   # a turned sole reaches further
    ax.set_ylim(min(y) - reach, max(y) + 1.8 * reach)    # room for the legend above the feet
    ax.legend(fontsize=7, loc='upper center', ncol=6)
    fig.tight_layout()
    return fig


def hip_y_figure(plan, what: str):
    """Return the hip y over time with the lateral ZMP and the lateral support shaded."""
    t = plan.grid(RATE_HZ)
    s = plan.sample(t)
    col = columns_of(plan.channels)
    lo, hi, (left, right) = lateral_support(plan, contact_points(plan, t, s.position),
                                            s.position)
    single = left ^ right
    fig, ax = plt.subplots(figsize=(9, 4))
    ax.fill_between(t, lo, hi, where=single, color='tab:green', alpha=0.3, lw=0,
                    label="single support: the stance foot's y extent")
    ax.fill_between(t, lo, hi, where=left & right, color='tab:orange', alpha=0.2, lw=0,
                    label="double support: both feet's y extent")
    ax.plot(t, s.zmp_y_m, 'k-', lw=1.2, label=f'ZMP y ({plan.params.zmp.model} model)')
    ax.plot(t, s.position[:, col['hip_y']], '--', color='tab:purple', lw=1.2, label='hip y')
    ax.set_xlabel('t [s]')
    ax.set_ylabel('y [m]')
    summary = plan.summary
    ax.set_title(f'{what[0].upper()}{what[1:]} in 3D: hip y and lateral ZMP; lateral margin '
                 f'{1000 * summary["lateral_margin_m"]:.1f} mm single, '
                 f'{1000 * summary["double_support_lateral_margin_m"]:.1f} mm double support',
                 fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc='upper right')
    fig.tight_layout()
    return fig


def leg_points(plan: WalkPlan, samples: Samples) -> tuple:
    """
    Return per leg (left, right) its hip joint's and its knee's (x, y, z), each (n, 3).

    From the hip point, ``leg.hip_width_m / 2`` to the side, and the planned hip yaw, roll
    and pitch: the knee is the thigh ``Rz(yaw) Rx(roll) Ry(pitch) (0, 0, -thigh)`` from the
    hip joint.
    """
    col, leg = columns_of(plan.channels), plan.params.leg
    hip = samples.position[:, [col['hip_x'], col['hip_y'], col['hip_z']]]
    joints, knees = [], []
    for f in range(len(FEET)):
        y, r, q = (samples.joint_position[:, len(KINDS) * f + KINDS.index(kind)]
                   for kind in ('hip_yaw', 'hip_roll', 'hip_pitch'))
        joint = hip + np.array([0.0, (0.5 if f == 0 else -0.5) * leg.hip_width_m, 0.0])
        # Rx(roll) Ry(pitch) (0, 0, -1), then turned by the yaw about z
        u = np.column_stack([-np.sin(q), np.cos(q) * np.sin(r), -np.cos(q) * np.cos(r)])
        thigh = leg.thigh_length_m * np.column_stack(
            [np.cos(y) * u[:, 0] - np.sin(y) * u[:, 1], np.sin(y) * u[:, 0] + np.cos(y) * u[:, 1],
             u[:, 2]])
        joints.append(joint)
        knees.append(joint + thigh)
    return joints, knees


def front_animation(plan, path: Path, fps: float = 20.0) -> Path:
    """Write the walk seen from the front (y-z) as a GIF: pelvis, legs, soles, ZMP."""
    t = np.arange(0.0, plan.duration_s + 1e-9, 1.0 / fps)
    s = plan.sample(t)
    leg, g, col = plan.params.leg, foot_geometry(plan.params), columns_of(plan.channels)
    half_hip, half_foot = 0.5 * leg.hip_width_m, 0.5 * plan.params.foot.width_m
    hy, hz = s.position[:, col['hip_y']], s.position[:, col['hip_z']]
    fig, ax = plt.subplots(figsize=(3.8, 5.2))
    ax.set_xlim(-0.25, 0.25)
    ax.set_ylim(-0.05, hz.max() + 0.4)
    ax.set_aspect('equal')
    ax.set_xlabel('y [m] (left +)')
    ax.set_ylabel('z [m]')
    ax.grid(True, alpha=0.3)
    legs = [ax.plot([], [], '-o', color=c, lw=2, ms=3)[0] for c in FOOT_COLORS]
    grounds = [ax.plot([], [], '-', color='saddlebrown', lw=2)[0] for _ in FEET]
    pelvis, = ax.plot([], [], 'k-', lw=3)
    zmp, = ax.plot([], [], 'kx', ms=8, mew=2, label='planned ZMP y')
    ax.legend(fontsize=7, loc='upper right')
    title = ax.set_title('')
    joint, knee = leg_points(plan, s)

    def draw(i):
        for f, side in enumerate(FEET):
            ax_, az, p = s.position[i, 3 * f:3 * f + 3]
            ay = s.position[i, col[f'{side}_ankle_y']]
            sole_z = g.sole_point(ax_, az, p, 0.0)[1]
            legs[f].set_data([joint[f][i, 1], knee[f][i, 1], ay, ay, ay - half_foot,
                              ay + half_foot],
                             [joint[f][i, 2], knee[f][i, 2], az, sole_z, sole_z, sole_z])
            h = float(plan.ground.height(ax_))
            grounds[f].set_data([ay - 2 * half_foot, ay + 2 * half_foot], [h, h])
        pelvis.set_data([hy[i] - half_hip, hy[i], hy[i], hy[i], hy[i] + half_hip],
                        [hz[i], hz[i], hz[i] + 0.3, hz[i], hz[i]])
        zmp.set_data([s.zmp_y_m[i]], [float(plan.ground.height(s.zmp_x_m[i]))])
        title.set_text(f'front view, t = {t[i]:.2f} s')
        return legs + grounds + [pelvis, zmp, title]

    anim = FuncAnimation(fig, draw, frames=len(t), blit=False)
    anim.save(path, writer=PillowWriter(fps=fps))
    plt.close(fig)
    return path


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_figures_3d(params, out: Path, paths, walks=WALKS_3D, fps: float = 20.0):
    """
    Write the 3D figures of ``walks`` (``walk.lateral`` on) into ``out``; append the paths.

    The first walk gets the front-view animation too. A walk that cannot be planned with the
    given parameters (a ParameterError or PlanningError) is skipped with a warning.
    """
    for k, (name, overrides, what, *goal) in enumerate(walks):
        to = dict(zip(('goal_x_m', 'goal_y_m', 'goal_yaw_rad'), goal[0])) if goal else {}
        try:
            walk_params = params.with_overrides({**overrides, 'walk.lateral': True})
            if isinstance(goal[0] if goal else None, dict):
                to = {'strides': commands_at_steps(goal[0]['cmd_vel'], walk_params)}
            plan = plan_walk(walk_params, **to)
        except (ParameterError, PlanningError) as exc:
            print(f'biped_gait: warning: no 3D figures of {what} ({exc})', file=sys.stderr)
            continue
        paths.append(_save(top_view(plan, what), out / f'{name}_top.png'))
        paths.append(_save(hip_y_figure(plan, what), out / f'{name}_hip_y.png'))
        if k == 0:
            paths.append(front_animation(plan, out / f'{name}_front.gif', fps))
