"""
``biped_gait simulate`` of 3D walks (issue 15): a free-standing robot that does not fall.

The default walk, stairs of 4 x 4 cm and a takeover mid-walk are played on ``urdf/biped.urdf``
on a free base with twelve position servos: none falls, the pelvis stays within 30 mm of the
planned hip in x and y, and no foot in contact rolls or pitches more than 0.05 rad beyond
the plan. The same robot with the sagittal walk's hip (no sway) falls sideways.

They play on the robot of ``simulate``'s defaults (kp 2000 N m/rad, critical damping, rotor
inertia 0.01 kg m^2, sole torsion 0.02 m, the planned efforts fed forward); the second
release's (kp 5000, kv 60, torsion 0.06 m) is kept as a command-line check of the options.
"""

import contextlib
import io
import json

from biped_gait_planner.cli.main import main
from biped_gait_planner.core import interpolation as ip
from biped_gait_planner.core.legs3d import JOINT_NAMES_3D
from biped_gait_planner.core.params import GaitParams
from biped_gait_planner.core.planner import plan_walk
from biped_gait_planner.sim.settings import SECOND_RELEASE, SimSettings
from biped_gait_planner.sim.simulate3d import SimReport3D, simulate_3d
import pytest
from test_physics import Takeover

LATERAL = {'walk.lateral': True}
STAIRS = {'terrain.type': 'stairs', 'terrain.stair_height_m': 0.04, 'terrain.num_stairs': 4}
BASE_ERROR_M = 0.030
SECOND_RELEASE_OPTIONS = ['--kp', '5000', '--kv', '60', '--torsion', '0.06']
FOOT_ROTATION_RAD = 0.05


def _walked(report, name):
    print(f'[simulate3d] {name}: {report.describe()}')
    assert not report.fell, f'{name}: {report.fall_reason} at {report.fall_time_s} s'
    assert report.simulated_until_s >= report.walk_duration_s
    assert report.base_x_error_m <= BASE_ERROR_M, name
    assert report.base_y_error_m <= BASE_ERROR_M, name
    assert report.max_foot_roll_rad <= FOOT_ROTATION_RAD, name
    assert report.max_foot_pitch_rad <= FOOT_ROTATION_RAD, name
    assert report.base_roll_error_rad < 0.05 and report.max_slip_m < 0.01, name


@pytest.fixture(scope='module')
def default_run(tmp_path_factory):
    """Run ``biped_gait simulate`` on the default 3D walk; return status, stdout, JSON."""
    out = tmp_path_factory.mktemp('sim3d') / 'report.json'
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        status = main(['simulate', '--out', str(out), '-p', 'walk.lateral:=true'])
    return status, stdout.getvalue(), json.loads(out.read_text())


def test_the_default_3d_walk_walks_free_standing(default_run):
    status, stdout, report = default_run
    assert status == 0 and stdout.startswith('walked in 3D')
    assert set(report) == set(SimReport3D.__dataclass_fields__)
    assert set(report['peak_torque_nm']) == set(JOINT_NAMES_3D)
    assert report['peak_torque_nm']['left_hip_roll'] > 1.0  # the roll joints carry the sway
    assert report['settings'] == SimSettings().to_mapping()
    _walked(SimReport3D(**{**report, 'settings': SimSettings()}), 'default')
    assert report['cop_rms_error_y_m'] < 0.04   # the lateral CoP follows the planned ZMP
    assert report['settings']['feedforward'] is True and 'feedforward on' in stdout


def test_the_second_releases_robot_from_the_command_line(tmp_path):
    out = tmp_path / 'report.json'
    with contextlib.redirect_stdout(io.StringIO()):
        status = main(['simulate', '--out', str(out), '-p', 'walk.lateral:=true',
                       '-p', 'walk.num_steps:=1', *SECOND_RELEASE_OPTIONS])
    report = json.loads(out.read_text())
    assert status == 0 and report['settings'] == SECOND_RELEASE.to_mapping()
    _walked(SimReport3D(**{**report, 'settings': SECOND_RELEASE}), 'second release, 1 step')


def test_feedforward_lets_softer_servos_track_the_plan():
    """At kp 2000 the planned efforts fed forward keep the pelvis several times closer."""
    plan = plan_walk(GaitParams().with_overrides(LATERAL | {'walk.num_steps': 2}))
    on, off = (simulate_3d(plan, SimSettings(kp_nm_per_rad=2000.0, feedforward=ff))
               for ff in (True, False))
    print(f'[simulate3d] kp 2000 feedforward on: {on.describe()}\noff: {off.describe()}')
    _walked(on, 'feedforward at kp 2000')
    assert on.settings.feedforward and not off.settings.feedforward
    assert 3.0 * on.base_pitch_error_rad < off.base_pitch_error_rad
    assert 3.0 * on.base_z_error_m < off.base_z_error_m


def test_without_feedforward_the_default_walk_still_walks():
    """Servos that take positions only: the stance legs sag a few mm under their load."""
    report = simulate_3d(plan_walk(GaitParams()), SimSettings(feedforward=False))
    print(f'[simulate3d] feedforward off: {report.describe()}')
    assert not report.fell, f'{report.fall_reason} at {report.fall_time_s} s'
    assert report.simulated_until_s >= report.walk_duration_s
    assert max(report.base_x_error_m, report.base_y_error_m) < 0.06
    # the paper's swing skims the floor before heel strike: the sagging leg lands early,
    # sliding, the robot hops and falls within the first steps
    paper = plan_walk(GaitParams().with_overrides({'swing.landing_height_m': 0.0}))
    skims = simulate_3d(paper, SimSettings(feedforward=False))
    assert skims.fell and skims.fall_time_s < 5.0


def test_stairs_of_4_by_4_cm_in_3d():
    _walked(simulate_3d(plan_walk(GaitParams().with_overrides(LATERAL | STAIRS)), SimSettings()),
            'stairs')


def test_a_takeover_mid_walk_in_3d():
    old = plan_walk(GaitParams().with_overrides(LATERAL))
    state = old.boundary_state(2.5)
    new = plan_walk(old.params.with_overrides({'step.length_m': 0.23}),
                    goal_x_m=old.goal_x_m + 0.5, start=state)
    _walked(simulate_3d(Takeover(old, new, state.time_s), SimSettings()), 'takeover')


def test_without_the_sway_the_robot_falls_sideways():
    plan = plan_walk(GaitParams().with_overrides(LATERAL))
    still = plan.with_lateral(plan.lateral.with_hip_y(ip.constant(0.0, plan.duration_s, 0.0)))
    report = simulate_3d(still, SimSettings())
    assert report.fell and 'rolled' in report.fall_reason
    assert report.fall_time_s < plan.swing_start_s[2]   # within the first steps


def test_a_sole_width_other_than_the_urdfs_is_refused(capsys):
    assert main(['simulate', '-p', 'walk.lateral:=true', '-p', 'walk.num_steps:=1',
                 '-p', 'foot.width_m:=0.1']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'foot.width_m' in err[0] and 'URDF' in err[0]
