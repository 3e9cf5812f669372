"""
The simulated robot's settings and ``biped_gait robustness`` (SPEC 16), on real MuJoCo models.

The settings are read back from the compiled model (gains, rotor inertia, friction, masses,
the pelvis centre of mass) and from MuJoCo's data (the contacts' friction, the push's
``xfrc_applied``); a huge push makes a cell fall and the CLI exit 1; ``--quick`` on a one-step
sagittal walk writes its JSON and figure, exits as its cells say, and gives the same results
with one and two worker processes; bad input exits 2 naming the argument.
"""

import contextlib
import io
import json

from biped_gait_planner.cli.main import main
from biped_gait_planner.core.params import GaitParams
from biped_gait_planner.core.planner import plan_walk
from biped_gait_planner.sim.inverse import planned_state_3d
from biped_gait_planner.sim.robustness import grid, push_times, QUICK_CELLS, run_cell
from biped_gait_planner.sim.settings import apply_push, Push, SimSettings, SOLE_CONDIM
from biped_gait_planner.sim.simulate import build_simulation
from biped_gait_planner.sim.simulate3d import build_simulation_3d
import mujoco
import numpy as np
import pytest

ONE_STEP = {'walk.num_steps': 1}
SAGITTAL_ONE_STEP = ['-p', 'walk.num_steps:=1', '-p', 'walk.lateral:=false']
CHANGED = SimSettings(kp_nm_per_rad=1500.0, armature_kg_m2=0.02, torsion_m=0.03, friction=0.7,
                      mass_scale=1.1, pelvis_com_offset_m=(0.01, -0.01))


def _run(argv):
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        status = main(argv)
    return status, stdout.getvalue(), stderr.getvalue()


@pytest.fixture(scope='module')
def plan3d():
    return plan_walk(GaitParams().with_overrides(ONE_STEP))


def _inertia_diagonal(model, qpos):
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_forward(model, data)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    return np.diag(full)


def test_settings_reach_the_compiled_3d_model(plan3d):
    default = build_simulation_3d(plan3d)
    m = build_simulation_3d(plan3d, CHANGED)
    qpos = planned_state_3d(m, plan3d, plan3d.sample(np.zeros(1)))[0][0]
    diagonal = _inertia_diagonal(m, qpos)
    for name in plan3d.joint_names:
        joint = m.joint(name)
        position, velocity = m.actuator(name + '_position'), m.actuator(name + '_velocity')
        assert m.actuator_gainprm[position.id, 0] == 1500.0
        assert m.actuator_biasprm[position.id, 1] == -1500.0
        assert m.dof_armature[joint.dofadr[0]] == 0.02
        # critical damping: kv = 2 sqrt(kp I), I the inertia below the joint plus the rotor
        kv = m.actuator_gainprm[velocity.id, 0]
        assert m.actuator_biasprm[velocity.id, 2] == -kv
        assert kv == pytest.approx(2.0 * np.sqrt(1500.0 * diagonal[joint.dofadr[0]]))
        assert diagonal[joint.dofadr[0]] > 0.02
    robot_bodies = np.arange(1, m.nbody)
    assert np.allclose(m.body_mass[robot_bodies], 1.1 * default.body_mass[robot_bodies])
    assert np.allclose(m.body_inertia[robot_bodies], 1.1 * default.body_inertia[robot_bodies])
    pelvis = m.body('pelvis').id
    assert np.allclose(m.body_ipos[pelvis], default.body_ipos[pelvis] + [0.01, -0.01, 0.0])
    for name in ('left_foot', 'right_foot'):
        sole = np.flatnonzero(m.geom_bodyid == m.body(name).id)[0]
        assert m.geom_condim[sole] == SOLE_CONDIM
        assert m.geom_friction[sole][:2] == pytest.approx([0.7, 0.03])
    assert m.geom_friction[m.geom('floor').id] == pytest.approx([0.7, 0.0, 0.0])
    # the contacts MuJoCo makes of them: the soles' friction and torsion, condim 4
    data = mujoco.MjData(m)
    data.qpos[:] = qpos
    mujoco.mj_forward(m, data)
    assert data.ncon >= 8
    for contact in data.contact:
        assert contact.dim == SOLE_CONDIM
        assert contact.friction[:3] == pytest.approx([0.7, 0.7, 0.03])


def test_given_damping_and_the_sagittal_model():
    plan = plan_walk(GaitParams().with_overrides({**ONE_STEP, 'walk.lateral': False}))
    robot = build_simulation(plan, SimSettings(kp_nm_per_rad=3000.0, kv_nm_s_per_rad=40.0))
    m = robot.model
    velocity = [m.actuator(name + '_velocity').id for name in ('left_knee_pitch',
                                                               'right_ankle_pitch')]
    assert (m.actuator_gainprm[velocity, 0] == 40.0).all()
    assert (m.actuator_gainprm[[m.actuator('left_hip_pitch_position').id], 0] == 3000.0).all()
    assert m.geom_condim[robot.foot_geom].tolist() == [SOLE_CONDIM, SOLE_CONDIM]


def test_the_push_is_applied_in_its_window_only(plan3d):
    m = build_simulation_3d(plan3d)
    data = mujoco.MjData(m)
    pelvis = m.body('pelvis').id
    settings = SimSettings(push=Push(10.0, -5.0, 1.0, 0.2))
    for t, expected in ((0.99, 0.0), (1.0, 1.0), (1.1, 1.0), (1.1999, 1.0), (1.2, 0.0)):
        apply_push(data, pelvis, settings, t)
        assert data.xfrc_applied[pelvis].tolist() == [10.0 * expected, -5.0 * expected, 0, 0,
                                                      0, 0]
        assert not data.xfrc_applied[np.arange(m.nbody) != pelvis].any()


def test_push_times_and_the_grid(plan3d):
    times = push_times(plan3d)
    start = plan3d.swing_start_s[plan3d.num_swings // 2]
    assert times['early_single'] == pytest.approx(start + 0.15)
    assert times['double'] == pytest.approx(start + 0.9)
    assert times['mid_single'] + 0.1 == pytest.approx(start + 0.525)
    cells = grid(plan3d)
    assert len(cells) == 6 + 4 + 2 + 1 + 12 and len({c.name for c in cells}) == len(cells)
    pushes = [c.settings.push for c in cells if c.group == 'push']
    assert {(p.force_x_n, p.force_y_n) for p in pushes} == {(10, 0), (-10, 0), (0, 10),
                                                            (0, -10)}
    assert all(p.duration_s == 0.2 for p in pushes)
    assert [c.name for c in grid(plan3d, quick=True)] == list(QUICK_CELLS)
    sagittal = plan_walk(GaitParams().with_overrides({**ONE_STEP, 'walk.lateral': False}))
    assert len(grid(sagittal)) == 6 + 2 + 2 + 1 + 6   # no y: no CoM y offsets, no sideways pushes


def test_a_huge_push_falls_after_it_starts():
    plan = plan_walk(GaitParams().with_overrides({**ONE_STEP, 'walk.lateral': False}))
    cell = next(c for c in grid(plan) if c.name == 'push_forward_mid_single')
    huge = cell.settings.but(push=Push(3000.0, 0.0, cell.settings.push.start_s, 0.2))
    result = run_cell(plan, type(cell)(cell.name, cell.group, 'a huge push', huge))
    assert result.fell and not result.passed and result.fall_reason
    assert result.fall_time_s >= huge.push.start_s
    assert result.to_mapping()['fell'] is True


def test_simulate_falls_under_a_huge_push_and_exits_1():
    status, stdout, _ = _run(['simulate', *SAGITTAL_ONE_STEP, '--push', '3000', '0', '0.2',
                              '0.2'])
    assert status == 1 and stdout.startswith('fell at t = ')
    assert 'push (3000, 0) N at t = 0.2 s for 0.2 s' in stdout


@pytest.fixture(scope='module')
def quick_runs(tmp_path_factory):
    """``robustness --quick`` of a one-step sagittal walk with 1 and 2 jobs."""
    folder = tmp_path_factory.mktemp('robustness')
    runs = {}
    for jobs in (1, 2):
        out = folder / f'report{jobs}.json'
        figure = folder / f'cells{jobs}.png'
        status, stdout, stderr = _run(['robustness', '--quick', *SAGITTAL_ONE_STEP, '--jobs',
                                       str(jobs), '--out', str(out), '--figure', str(figure)])
        runs[jobs] = (status, stdout, stderr, json.loads(out.read_text()), figure)
    return runs


def test_quick_writes_its_report_and_exits_as_its_cells_say(quick_runs):
    status, stdout, stderr, report, figure = quick_runs[2]
    cells = report['cells']
    assert [c['name'] for c in cells] == list(QUICK_CELLS)
    assert report['quick'] is True and report['num_cells'] == len(QUICK_CELLS)
    assert report['passed'] == all(c['passed'] for c in cells)
    assert status == (0 if report['passed'] else 1)
    assert report['num_fell'] == sum(c['fell'] for c in cells)
    for cell in cells:
        assert set(cell) == {'name', 'group', 'description', 'settings', 'passed', 'fell',
                             'fall_time_s', 'fall_reason', 'base_error_m', 'base_error_limit_m',
                             'end_error_m', 'peak_torque_nm', 'peak_torque_joint'}
        assert cell['passed'] == (not cell['fell'] and cell['base_error_m'] <= cell[
            'base_error_limit_m'])
        assert (cell['fall_time_s'] is None) == (not cell['fell'])
        assert cell['base_error_limit_m'] == (0.05 if cell['settings']['kp_nm_per_rad'] < 2000
                                              else 0.03)
        assert cell['name'] in stdout   # the table
    assert sum(' base error ' in line for line in stderr.splitlines()) == len(cells)
    assert figure.stat().st_size > 10000


def test_the_results_do_not_depend_on_the_number_of_jobs(quick_runs):
    assert quick_runs[1][3] == quick_runs[2][3]
    assert quick_runs[1][0] == quick_runs[2][0] and quick_runs[1][1] == quick_runs[2][1]


@pytest.mark.parametrize('argv, named', [
    (['robustness', '--jobs', '0'], '--jobs'),
    (['robustness', '--jobs', 'two'], '--jobs'),
    (['robustness', '-p', 'walk.num_steps:=0'], 'walk.num_steps'),
    (['robustness', '--quick', '--out', '/nonexistent/r.json'], '--out'),
    (['simulate', '--kp', '0'], '--kp'),
    (['simulate', '--torsion', '-0.01'], '--torsion'),
    (['simulate', '--friction', 'nan'], '--friction'),
    (['simulate', '--push', '10', '0', '1'], '--push'),
    (['simulate', '--push', '10', '0', '1', '0'], '--push')])
def test_bad_input_exits_2_naming_the_argument(argv, named):
    status, stdout, stderr = _run(argv)
    assert status == 2 and not stdout
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('biped_gait: error: ') and named in lines[0]


@pytest.mark.parametrize('goal', [('1.0', '0.5', '1.5707963267948966'), ('-0.5', '0', '0')])
def test_quick_passes_for_a_walk_in_the_plane_that_turns_and_one_back(goal):
    # The first walk of the plane: side steps to (1.0, 0.5), then a quarter turn in place;
    # and steps back.
    status, stdout, stderr = _run(['robustness', '--quick', '--goal', *goal, '--jobs', '2'])
    assert status == 0, stdout + stderr
    assert f'{len(QUICK_CELLS)} of {len(QUICK_CELLS)} cells passed, 0 fell' in stdout
