"""
``biped_gait simulate`` and the MuJoCo model behind it (issue 11, item 4).

The exact ZMP by inverse dynamics is checked against hand computations (a static pose: the
centre of mass; a pelvis accelerated and turned with the legs fixed: the sum over the bodies),
and against finite differences of the planned motion. The command is run on short walks: a
bad parameter, the report and its JSON, a walk that falls and one that stands still, and the
time series kept for figures (``simulate_with_trace``).
"""

import contextlib
import io
import json

from biped_gait_planner.cli.main import main
from biped_gait_planner.core.legs import JOINT_NAMES
from biped_gait_planner.core.params import GaitParams
from biped_gait_planner.core.planner import plan_walk
from biped_gait_planner.sim.inverse import (exact_zmp_on_support, inverse_robot, planned_state,
                                            planned_zmp_x, zmp_x_of_motion)
from biped_gait_planner.sim.model import (FOOT_BODIES, servo_controls, terrain_boxes,
                                          zmp_x_of_wrench)
from biped_gait_planner.sim.simulate import (build_simulation, ContactPhase, SimReport, simulate,
                                             simulate_with_trace, TIMESTEP_S, TRACE_INTERVAL_S)
import mujoco
import numpy as np
import pytest

#: These tests are of the sagittal walk (walk.lateral false) and its planar robot.
SAGITTAL = GaitParams().with_overrides({'walk.lateral': False})

#: A one-step walk of 5 cm with flat feet: the robot stands nearly still.
STAND_STILL = ['walk.lateral:=false', 'walk.num_steps:=1', 'step.length_m:=0.05',
               'swing.apex_x_m:=0.05', 'foot.toe_off_angle_rad:=0.0',
               'foot.heel_strike_angle_rad:=0.0', 'hip.liftoff_offset_m:=0.02',
               'hip.touchdown_offset_m:=0.02']
#: The paper's hip offsets made tiny: the hip lags far behind the feet and the ZMP leaves the
#: support by far (planned only because walk.allow_infeasible says so).
UNWALKABLE = ['walk.lateral:=false', 'walk.num_steps:=1', 'walk.allow_infeasible:=true',
              'hip.mode:=offsets', 'hip.liftoff_offset_m:=0.01', 'hip.touchdown_offset_m:=0.01']
#: Some poses: (base x, base z, base pitch) and the joints of JOINT_NAMES.
POSES = [((0.0, 0.62, 0.0), (0.3, 0.5, -0.8, -0.2, 0.4, -0.2)),
         ((0.4, 0.55, 0.1), (-0.5, 1.2, 0.3, 0.6, 0.2, -0.9)),
         ((-0.2, 0.7, -0.2), (0.0, 0.0, 0.0, 0.1, 0.1, 0.1))]


def _state(robot, base, joints):
    q = np.zeros(robot.model.nq)
    q[robot.base_qpos] = base
    q[robot.joint_qpos] = joints
    return q


def _bodies(robot, qpos):
    """Return mass, centre of mass (x, z), pitch and world inertia about y of every body."""
    m = robot.model
    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    mujoco.mj_kinematics(m, d)
    # I_yy of R diag(I) R^T, R the principal axes in the world
    inertia = np.sum(d.ximat.reshape(-1, 3, 3)[:, 1, :] ** 2 * m.body_inertia, axis=1)
    frame = d.xmat.reshape(-1, 3, 3)
    pitch = np.arctan2(frame[:, 0, 2], frame[:, 0, 0])
    return m.body_mass.copy(), d.xipos[:, 0].copy(), d.xipos[:, 2].copy(), pitch, inertia


def _formula(mass, x, z, ddx, ddz, inertia, ddtheta, height_m, g):
    """x_zmp = [sum m (z'' + g) x - sum m x'' (z - h) - sum I theta''] / sum m (z'' + g)."""
    num = np.sum(mass * (ddz + g) * x - mass * ddx * (z - height_m) - inertia * ddtheta)
    return num / np.sum(mass * (ddz + g))


@pytest.fixture(scope='module')
def robot():
    """Return the inverse-dynamics robot."""
    return inverse_robot()


def test_static_zmp_is_the_centre_of_mass(robot):
    m = robot.model
    d = mujoco.MjData(m)
    for base, joints in POSES:
        q = _state(robot, base, joints)
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        com_x = d.subtree_com[0, 0]
        for h in (0.0, 0.1):
            zmp = zmp_x_of_motion(robot, q, np.zeros(m.nv), np.zeros(m.nv), height_m=h)
            assert zmp[0] == pytest.approx(com_x, abs=1e-9)


@pytest.mark.parametrize('acc', [(2.0, 0.0, 0.0), (-1.5, 3.0, 0.0), (0.5, -2.0, 4.0)])
def test_zmp_of_the_pelvis_accelerated_with_the_legs_fixed(robot, acc):
    """Base accelerations (x'', z'', theta'') from rest: every body moves with the pelvis."""
    m = robot.model
    g = -m.opt.gravity[2]
    ax, az, alpha = acc
    for base, joints in POSES:
        q = _state(robot, base, joints)
        qacc = np.zeros(m.nv)
        qacc[robot.base_dof] = acc
        mass, x, z, _, inertia = _bodies(robot, q)
        # a point r of the rigid robot: r'' = a + alpha y x (r - o)
        ddx = ax + alpha * (z - base[1])
        ddz = az - alpha * (x - base[0])
        for h in (0.0, 0.05):
            expected = _formula(mass, x, z, ddx, ddz, inertia, alpha, h, g)
            zmp = zmp_x_of_motion(robot, q, np.zeros(m.nv), qacc, height_m=h)
            assert zmp[0] == pytest.approx(expected, abs=1e-9)
    # the plain case of the issue: a horizontal push moves the ZMP back by a z_c / g
    q = _state(robot, *POSES[0])
    mass, x, z, _, _ = _bodies(robot, q)
    com_x, com_z = np.sum(mass * x) / mass.sum(), np.sum(mass * z) / mass.sum()
    qacc = np.zeros(m.nv)
    qacc[robot.base_dof[0]] = 2.0
    zmp = zmp_x_of_motion(robot, q, np.zeros(m.nv), qacc)[0]
    assert zmp == pytest.approx(com_x - 2.0 * com_z / g, abs=1e-9)


def test_exact_zmp_of_a_plan_matches_finite_differences(robot):
    """The plan's joint and base rates, as qvel and qacc, are those of its positions."""
    plan = plan_walk(SAGITTAL.with_overrides({'walk.num_steps': 1}))
    g = -robot.model.opt.gravity[2]
    dt = 1e-4
    for t in (0.3, 0.95, 1.4):
        rows = [_bodies(robot, planned_state(robot, plan.sample(np.array([t + k * dt])))[0][0])
                for k in (-1, 0, 1)]
        mass, x, z, _, inertia = rows[1]
        ddx = (rows[0][1] - 2.0 * x + rows[2][1]) / dt ** 2
        ddz = (rows[0][2] - 2.0 * z + rows[2][2]) / dt ** 2
        ddtheta = (rows[0][3] - 2.0 * rows[1][3] + rows[2][3]) / dt ** 2
        expected = _formula(mass, x, z, ddx, ddz, inertia, ddtheta, 0.0, g)
        assert planned_zmp_x(plan, [t])[0] == pytest.approx(expected, abs=2e-4)


def test_cop_of_the_base_reaction_is_that_of_the_contact_forces():
    """Standing on both feet, the base joints' constraint force gives the contacts' CoP."""
    plan = plan_walk(SAGITTAL.with_overrides({'walk.num_steps': 1}))
    sim = build_simulation(plan)
    m = sim.model
    d = mujoco.MjData(m)
    s = plan.sample(np.zeros(1))
    d.qpos[:] = planned_state(sim, s)[0][0]
    d.ctrl[:] = servo_controls(s, feedforward=False)[0]
    for _ in range(int(0.2 / TIMESTEP_S)):
        mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    num = den = 0.0
    force = np.zeros(6)
    for i in range(d.ncon):
        mujoco.mj_contactForce(m, d, i, force)
        world = d.contact.frame[i].reshape(3, 3).T @ force[:3]
        num += d.contact.pos[i][0] * world[2] - d.contact.pos[i][2] * world[0]
        den += world[2]
    reaction = d.qfrc_constraint[sim.base_dof]
    cop = zmp_x_of_wrench(d.qpos[0], d.qpos[1], *reaction, 0.0)
    assert d.ncon >= 8 and den == pytest.approx(reaction[1], rel=1e-9)
    assert cop == pytest.approx(num / den, abs=1e-9)


def test_only_the_soles_collide_and_other_bodies_are_seen_on_the_ground():
    plan = plan_walk(SAGITTAL.with_overrides({'walk.num_steps': 1}))
    sim = build_simulation(plan)
    m = sim.model
    feet = {m.body(name).id for name in FOOT_BODIES}
    for geom in range(m.ngeom):
        body = m.geom_bodyid[geom]
        if body == 0:
            continue
        assert sim.body_geom[geom] == (body not in feet)
        assert m.geom_conaffinity[geom] & m.geom_contype[sim.ground_geom].max()
    # no two robot geoms can ever touch
    robot_geoms = np.flatnonzero(m.geom_bodyid > 0)
    for a in robot_geoms:
        for b in robot_geoms:
            assert not (m.geom_contype[a] & m.geom_conaffinity[b])
    # the pelvis let down to the floor makes a contact that the simulation reads as a fall
    d = mujoco.MjData(m)
    d.qpos[sim.base_qpos] = (0.0, 0.0, 0.0)
    mujoco.mj_forward(m, d)
    geoms = d.contact.geom
    assert d.ncon and sim.body_geom[geoms].any()


def test_terrain_boxes_follow_the_planner_ground():
    stairs = plan_walk(SAGITTAL.with_overrides(
        {'terrain.type': 'stairs', 'walk.num_steps': 4, 'terrain.num_stairs': 3}))
    boxes, floor = terrain_boxes(stairs)
    length = stairs.params.step.length_m
    rise = stairs.params.terrain.stair_height_m
    assert floor == 0.0 and len(boxes) == 3
    for i, box in enumerate(boxes, start=1):
        assert box.x_lo_m == pytest.approx((i - 0.5) * length, abs=1e-9)
        assert box.top_m == pytest.approx(i * rise)
        mid = 0.5 * (box.x_lo_m + box.x_hi_m)
        assert stairs.ground.height(np.array([mid]))[0] == pytest.approx(box.top_m)
    obstacles = plan_walk(SAGITTAL.with_overrides(
        {'terrain.type': 'obstacles', 'terrain.obstacles_m': [0.36, 0.03, 0.02],
         'walk.num_steps': 3}))
    boxes, _ = terrain_boxes(obstacles)
    assert [(b.x_lo_m, b.x_hi_m, b.top_m) for b in boxes] == \
        [tuple(row) for row in obstacles.ground.boxes()]
    rough = plan_walk(SAGITTAL.with_overrides(
        {'terrain.type': 'rough', 'walk.num_steps': 3,
         'terrain.foothold_heights_m': [0.01, -0.01, 0.0],
         'terrain.foothold_slopes_rad': [0.05, 0.0, 0.0]}))
    boxes, floor = terrain_boxes(rough)
    for hold in rough.footholds:
        box = next(b for b in boxes if b.x_lo_m <= hold.x_m <= b.x_hi_m)
        assert box.surface_z(hold.x_m) == pytest.approx(hold.height_m, abs=1e-12)
        assert box.slope_rad == hold.slope_rad
        assert floor < box.surface_z(box.x_lo_m) and floor < box.surface_z(box.x_hi_m)
    build_simulation(rough)   # the tilted boxes compile


def test_bad_parameter_is_one_line_and_exit_2(capsys):
    assert main(['simulate', '-p', 'walk.num_steps:=0']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('biped_gait: error: walk.num_steps')
    # a plan for other feet than the URDF's cannot be played on it
    assert main(['simulate', '-p', 'walk.num_steps:=1', '-p', 'foot.toe_length_m:=0.1']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'foot.toe_length_m' in err[0] and 'URDF' in err[0]


@pytest.fixture(scope='module')
def standing(tmp_path_factory):
    """Run ``biped_gait simulate`` on the stand-still walk; return status, outputs, JSON."""
    out = tmp_path_factory.mktemp('sim') / 'report.json'
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        status = main(['simulate', '--out', str(out), '--no-feedforward']
                      + [a for p in STAND_STILL for a in ('-p', p)])
    return status, stdout.getvalue(), stderr.getvalue(), json.loads(out.read_text())


def test_standing_still_does_not_fall(standing):
    status, stdout, _, report = standing
    assert status == 0 and stdout.startswith('walked')
    assert report['settings']['feedforward'] is False and 'feedforward off' in stdout
    assert report['fell'] is False and report['fall_reason'] is None
    assert report['base_x_error_m'] < 0.02 and report['base_z_error_m'] < 0.01
    assert report['max_slip_m'] < 0.005 and report['max_foot_rotation_rad'] < 0.02
    assert abs(report['end_pitch_rad']) < 0.02 and report['end_speed_m_s'] < 0.01


def test_report_has_every_field_and_its_json(standing):
    _, stdout, stderr, report = standing
    assert set(report) == set(SimReport.__dataclass_fields__)
    assert set(report['peak_torque_nm']) == set(JOINT_NAMES)
    assert all(v > 0 for v in report['peak_torque_nm'].values())
    assert report['timestep_s'] <= 0.00025
    assert report['num_samples'] == round((0.5 + report['walk_duration_s'] + 1.0)
                                          / report['timestep_s']) + 1
    # two contact phases per foot: standing until its swing, and from its landing on
    assert sorted(c['foot'] for c in report['contacts']) == ['left', 'left', 'right', 'right']
    assert all(set(c) == set(ContactPhase.__dataclass_fields__) for c in report['contacts'])
    assert report['contacts'][0]['start_s'] == pytest.approx(-0.5)
    assert 'simulated 1 of' in stderr and len(stdout.strip().splitlines()) <= 8


def test_an_unwalkable_plan_falls(tmp_path, capsys):
    out = tmp_path / 'fall.json'
    status = main(['simulate', '--out', str(out)] + [a for p in UNWALKABLE for a in ('-p', p)])
    captured = capsys.readouterr()
    report = json.loads(out.read_text())
    assert status == 1 and captured.out.startswith('fell at t = ')
    assert report['fell'] is True and report['fall_reason']
    assert 0.0 < report['fall_time_s'] < report['walk_duration_s']
    assert report['simulated_until_s'] == report['fall_time_s']
    assert report['num_samples'] < round((1.5 + report['walk_duration_s']) / TIMESTEP_S)


def test_exact_zmp_on_the_support_line_is_that_on_the_floor_on_level_ground():
    plan = plan_walk(SAGITTAL.with_overrides({'walk.num_steps': 1}))
    t = np.linspace(0.0, plan.duration_s, 97)
    exact = exact_zmp_on_support(plan, t)
    assert np.allclose(exact, planned_zmp_x(plan, t), atol=1e-9)
    assert np.abs(exact - plan.sample(t).zmp_x_m).max() < 1e-4


def test_the_trace_of_a_fall_every_5_ms_up_to_the_fall():
    plan = plan_walk(SAGITTAL.with_overrides({   # UNWALKABLE
        'walk.num_steps': 1, 'walk.allow_infeasible': True, 'hip.mode': 'offsets',
        'hip.liftoff_offset_m': 0.01, 'hip.touchdown_offset_m': 0.01}))
    report, trace = simulate_with_trace(plan)
    assert report.fell and report.to_mapping() == simulate(plan).to_mapping()
    assert not {'t_s', 'cop_x_m', 'pelvis_x_m'} & set(report.to_mapping())
    n = len(trace.t_s)
    assert n == (report.num_samples - 1) // round(TRACE_INTERVAL_S / TIMESTEP_S) + 1
    assert all(len(a) == n for a in (trace.cop_x_m, trace.pelvis_x_m, trace.ground_force_z_n))
    assert np.allclose(np.diff(trace.t_s), TRACE_INTERVAL_S)
    assert trace.t_s[0] == pytest.approx(-0.5) and trace.t_s[-1] <= report.fall_time_s
    assert report.fall_time_s - trace.t_s[-1] < TRACE_INTERVAL_S
    # the CoP is NaN exactly where the ground carries (nearly) nothing
    weight = 9.81 * inverse_robot().model.body_subtreemass[0]
    light = trace.ground_force_z_n <= 0.05 * weight
    assert (np.isnan(trace.cop_x_m) == light).all() and not light[trace.t_s > -0.4].all()
    # standing before the walk: the CoP is at the planned ZMP and the pelvis at the hip
    rest = (trace.t_s > -0.3) & (trace.t_s < 0.0)
    s = plan.sample(trace.t_s[rest])
    assert np.abs(trace.cop_x_m[rest] - s.zmp_x_m).max() < 0.01
    assert np.abs(trace.pelvis_x_m[rest] - s.position[:, 6]).max() < 0.01
