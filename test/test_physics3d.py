"""
3D walks a robot can walk (issue 15): the exact ZMP (x and y) inside the support polygon.

The exact ZMP is MuJoCo's inverse dynamics of ``urdf/biped.urdf`` on a free base for the
planned motion (the ground's whole reaction, force and moment), at every sample of a 1 kHz
grid. The support polygon is the convex hull of the sole corners in contact: MuJoCo's own
forward kinematics places the sole boxes; the plan's contact schedule says which corners
touch (all four of a flat foot, the two toe corners in toe-off, the two heel corners in heel
strike).
"""

from biped_gait_planner.core.lateral import zmp_xy
from biped_gait_planner.core.params import GaitParams
from biped_gait_planner.core.planner import plan_walk
from biped_gait_planner.core.stability import contact_points, support
from biped_gait_planner.core.step import foot_geometry
from biped_gait_planner.sim.inverse import inverse_model_3d, planned_state_3d, reaction_3d
from biped_gait_planner.sim.model import FOOT_BODIES
import mujoco
import numpy as np
import pytest
from scipy.spatial import ConvexHull

TOLERANCE_M = 0.005
LATERAL = {'walk.lateral': True}
CASES = {
    'default': {},
    'stairs_4x4cm': {'terrain.type': 'stairs', 'terrain.stair_height_m': 0.04,
                     'terrain.num_stairs': 4},
}


def _sole_corners(model, qpos):
    """Return per foot the (n, 4, 3) world corners of its sole: heel-left, heel-right, ..."""
    data = mujoco.MjData(model)
    out = [np.empty((len(qpos), 4, 3)) for _ in FOOT_BODIES]
    for k in range(len(qpos)):
        data.qpos[:] = qpos[k]
        mujoco.mj_kinematics(model, data)
        for foot, name in enumerate(FOOT_BODIES):
            geom = int(np.flatnonzero(model.geom_bodyid == model.body(name).id)[0])
            half = model.geom_size[geom]
            local = np.array([[sx * half[0], sy * half[1], -half[2]]
                              for sx in (-1.0, 1.0) for sy in (1.0, -1.0)])
            out[foot][k] = data.geom_xpos[geom] + local @ data.geom_xmat[geom].reshape(3, 3).T
    return out


def _outside(points, p):
    """Return the distance of ``p`` outside the convex hull of ``points`` (<= 0: inside)."""
    hull = ConvexHull(points)
    inside = np.max(hull.equations[:, :2] @ p + hull.equations[:, 2])
    if inside <= 0.0:
        return float(inside)
    best = np.inf
    corners = points[hull.vertices]
    for a, b in zip(corners, np.roll(corners, -1, axis=0)):
        u = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
        best = min(best, float(np.linalg.norm(a + u * (b - a) - p)))
    return best


def _exact_zmp_outside(plan, t):
    """Return the exact ZMP's largest distance outside the polygon and from the planner's."""
    s = plan.sample(t)
    model = inverse_model_3d()
    qpos, qvel, qacc = planned_state_3d(model, plan, s)
    points = contact_points(plan, t, s.position)
    x, y = zmp_xy(reaction_3d(model, qpos, qvel, qacc), support(points))
    corners = _sole_corners(model, qpos)
    g = foot_geometry(plan.params)
    worst = -np.inf
    for k in range(len(t)):
        touching = []
        for foot in range(2):
            lo_x, _, hi_x, _ = (c[k] for c in points[foot])
            if np.isnan(lo_x):
                continue
            col = 3 * foot
            toe_x = g.toe(*(s.position[k:k + 1, col + i] for i in range(3)))[0][0]
            heel_x = g.heel(*(s.position[k:k + 1, col + i] for i in range(3)))[0][0]
            if np.isclose(lo_x, hi_x) and np.isclose(lo_x, toe_x):
                touching.append(corners[foot][k, 2:])    # the toe corners
            elif np.isclose(lo_x, hi_x) and np.isclose(lo_x, heel_x):
                touching.append(corners[foot][k, :2])    # the heel corners
            else:
                touching.append(corners[foot][k])
        polygon = np.concatenate(touching)[:, :2]
        worst = max(worst, _outside(polygon, np.array([x[k], y[k]])))
    disagreement = max(np.abs(x - s.zmp_x_m).max(), np.abs(y - s.zmp_y_m).max())
    return worst, float(disagreement)


@pytest.mark.parametrize('case', sorted(CASES))
def test_exact_3d_zmp_stays_in_the_support_polygon_at_1khz(case):
    plan = plan_walk(GaitParams().with_overrides(LATERAL | CASES[case]))
    assert plan.infeasibility is None
    outside_m, disagreement_m = _exact_zmp_outside(plan, plan.grid(1000.0))
    print(f'[physics3d] {case}: exact ZMP {outside_m * 1e3:+.2f} mm outside the polygon '
          f'(negative: inside), planner vs MuJoCo {disagreement_m:.1e} m')
    assert outside_m <= TOLERANCE_M, f'{case}: {outside_m * 1e3:.2f} mm outside'
    assert disagreement_m < 1e-6   # the planner's 3D ZMP is MuJoCo's


def test_exact_3d_zmp_of_a_takeover_stays_in_the_support_polygon():
    old = plan_walk(GaitParams().with_overrides(LATERAL))
    state = old.boundary_state(2.5)
    changed = old.params.with_overrides({'step.length_m': 0.23})
    new = plan_walk(changed, goal_x_m=old.goal_x_m + 0.5, start=state)
    assert new.infeasibility is None
    # the streamed walk: the old plan until the boundary, the new one after it
    before, _ = _exact_zmp_outside(old, old.grid(1000.0)[old.grid(1000.0) <= state.time_s])
    after, disagreement_m = _exact_zmp_outside(new, new.grid(1000.0))
    print(f'[physics3d] takeover at {state.time_s:.2f} s: {before * 1e3:+.2f} mm before, '
          f'{after * 1e3:+.2f} mm after')
    assert max(before, after) <= TOLERANCE_M
    assert disagreement_m < 1e-6
    a, b = old.at_time(state.time_s), new.at_time(0.0)  # C2 hip: a continuous ZMP
    assert abs(a.zmp_x_m[0] - b.zmp_x_m[0]) < 1e-9
    assert abs(a.zmp_y_m[0] - b.zmp_y_m[0]) < 1e-9
