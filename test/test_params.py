"""Parameter model: defaults, Table I file, every rule names its parameter."""

import ast
import math
from pathlib import Path

from biped_gait_planner.core.errors import ParameterError
from biped_gait_planner.core.params import (GaitParams, load_params, PARAMETER_SPECS,
                                            parse_override, read_params_file, SPEC_BY_NAME)
from biped_gait_planner.core.phases import StepTimes
import pytest

PACKAGE = Path(__file__).resolve().parents[1] / 'biped_gait_planner'

TABLE_I = {
    'timing.double_support_s': 0.15, 'timing.apex_time_s': 0.5, 'timing.step_period_s': 0.9,
    'foot.ankle_height_m': 0.07, 'foot.heel_length_m': 0.08, 'foot.toe_length_m': 0.08,
    'swing.apex_x_m': 0.24, 'swing.apex_height_m': 0.12, 'step.length_m': 0.25,
    'foot.toe_off_angle_rad': 0.5, 'foot.heel_strike_angle_rad': 0.5,
    'hip.liftoff_offset_m': 0.10, 'hip.touchdown_offset_m': 0.11, 'hip.min_height_m': 0.62,
    'hip.max_height_m': 0.63,
}


def test_table1_file_holds_exactly_table1_as_floats():
    values = read_params_file('config/table1.yaml')
    assert values == TABLE_I
    assert all(isinstance(v, float) for v in values.values())


def test_defaults_are_table1_and_spec():
    mapping = GaitParams().to_mapping()
    for name, value in TABLE_I.items():
        assert mapping[name] == value
    assert mapping['walk.method'] == 3 and mapping['walk.boundary'] == 'rest'
    assert mapping['walk.contact'] == 'pivot' and mapping['walk.num_steps'] == 6
    assert mapping['walk.via_velocities'] == [0.0] * 8
    assert mapping['stream.rate_hz'] == 100.0 and mapping['record.storage'] == 'mcap'
    assert mapping['record.tail_s'] == 1.0
    assert GaitParams().with_overrides({'record.tail_s': 0}).record.tail_s == 0.0  # >= 0
    assert SPEC_BY_NAME['record.tail_s'].unit == 's'


def test_lateral_parameters_default_to_the_3d_walk_of_issue_15():
    params = GaitParams()
    assert params.walk.lateral is True
    assert (params.foot.width_m, params.leg.hip_width_m, params.zmp.margin_y_m) == (
        0.08, 0.12, 0.02)
    assert GaitParams().with_overrides({'zmp.margin_y_m': 0}).zmp.margin_y_m == 0.0  # >= 0
    # the lateral margin must leave room on the sole, but only where it is used
    assert GaitParams().with_overrides({'zmp.margin_y_m': 0.03}).zmp.margin_y_m == 0.03
    with pytest.raises(ParameterError, match=r'zmp.margin_y_m = 0.05.*foot.width_m / 2 \(0.04'):
        GaitParams().with_overrides({'zmp.margin_y_m': 0.05, 'walk.lateral': True})
    assert GaitParams().with_overrides({'zmp.margin_y_m': 0.05, 'walk.lateral': False})


@pytest.mark.parametrize('name, value', [('hip.mode', 'offsets'), ('hip.mode', 'optimized'),
                                         ('hip.optimize_offsets', True)])
def test_the_papers_hip_offsets_are_of_the_sagittal_walk(name, value):
    # the 3D walk's hip x and y follow the ZMP; the offsets need walk.lateral false
    with pytest.raises(ParameterError, match=rf'{name} = .*must be .* with walk.lateral.*'
                                             r'walk.lateral:=false'):
        GaitParams().with_overrides({name: value})
    assert GaitParams().with_overrides({name: value, 'walk.lateral': False})


def test_yaml_round_trip(tmp_path):
    params = GaitParams().with_overrides({'walk.method': 2,
                                          'terrain.obstacles_m': [0.4, 0.02, 0.02]})
    path = tmp_path / 'p.yaml'
    path.write_text(params.to_yaml())
    assert load_params(path) == params


def test_overrides_use_ros_syntax():
    params = load_params('config/table1.yaml', ['walk.method:=1',
                                                'walk.via_velocities:=[1, 2, 3, 4, 5, 6, 7, 8]',
                                                'step.length_m:=0.3'])
    assert params.walk.method == 1
    assert params.walk.via_velocities == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0)
    assert params.step.length_m == 0.3
    assert parse_override('hip.optimize_offsets:=true') == ('hip.optimize_offsets', True)


@pytest.mark.parametrize('name, value, words', [
    ('timing.double_support_s', 0.0, 'must be >'),
    ('timing.apex_time_s', 0.95, 'timing.double_support_s'),
    ('timing.apex_time_s', 0.1, 'timing.step_period_s'),
    ('timing.step_period_s', 0.1, 'timing.double_support_s'),
    ('foot.toe_off_angle_rad', math.pi / 2, '<'),
    ('foot.heel_strike_angle_rad', -0.1, '>='),
    ('swing.apex_x_m', 0.01, 'toe-off ankle x'),
    ('swing.apex_x_m', 0.49, 'heel-strike ankle x'),
    ('swing.apex_height_m', 0.09, 'contact ankle heights'),
    ('step.length_m', -0.25, 'must be >'),
    ('hip.liftoff_offset_m', -0.1, 'must be > 0'),
    ('hip.touchdown_offset_m', 0.0, 'must be > 0'),
    ('hip.max_height_m', 0.5, 'hip.min_height_m'),
    ('walk.method', 4, 'one of 1, 2, 3'),
    ('walk.boundary', 'free', 'one of rest, clamped, natural'),
    ('walk.contact', 'slide', 'one of pivot, knots'),
    ('walk.num_steps', 0, '>= 1'),
    ('walk.num_steps', 10001, '<= 10000'),
    ('walk.num_steps', 2.5, 'integer'),
    ('walk.via_velocities', [1.0], '8 values'),
    ('walk.via_velocities', [float('nan')] * 8, 'finite'),
    ('zmp.model', 'tripod', 'one of point, multibody'),
    ('terrain.type', 'mud', 'one of level'),
    ('terrain.obstacles_m', [0.1, 0.2], 'multiple of 3'),
    ('terrain.obstacles_m', [0.1, -0.2, 0.1], 'length > 0'),
    ('stream.rate_hz', 2000.0, '<= 1000'),
    ('record.storage', 'bag', 'one of mcap, sqlite3'),
    ('record.tail_s', -0.5, 'must be >= 0'),
    ('record.tail_s', float('inf'), 'finite'),
    ('step.length_m', float('inf'), 'finite'),
    ('step.length_m', 'long', 'number'),
    ('hip.optimize_offsets', 1, 'boolean'),
    ('no.such_parameter', 1.0, 'unknown parameter'),
    ('walk.lateral', 'yes', 'boolean'),
    ('foot.width_m', 0.0, 'must be > 0'),
    ('leg.hip_width_m', -0.12, 'must be > 0'),
    ('zmp.margin_y_m', -0.01, 'must be >= 0'),
])
def test_every_rule_names_parameter_value_and_rule(name, value, words):
    with pytest.raises(ParameterError) as info:
        GaitParams().with_overrides({name: value})
    assert info.value.name == name
    message = str(info.value)
    assert message.startswith(f'{name} = ')
    assert words in message


def test_update_is_all_or_nothing():
    base = GaitParams()
    with pytest.raises(ParameterError):
        base.with_overrides({'step.length_m': 0.3, 'timing.apex_time_s': 5.0})
    assert base.step.length_m == 0.25
    # a cross-parameter update is valid together though not one at a time
    both = base.with_overrides({'step.length_m': 0.15, 'hip.liftoff_offset_m': 0.05,
                                'hip.touchdown_offset_m': 0.05, 'swing.apex_x_m': 0.15})
    assert both.step.length_m == 0.15


def test_specs_have_descriptions_and_unique_names():
    names = [s.name for s in PARAMETER_SPECS]
    assert len(names) == len(set(names))
    assert all(s.description for s in PARAMETER_SPECS)
    read_only = {s.name for s in PARAMETER_SPECS if s.read_only}
    assert read_only == {'record.directory', 'record.storage'}


def test_bad_params_file_is_named(tmp_path):
    with pytest.raises(ParameterError, match='--params'):
        load_params(tmp_path / 'missing.yaml')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('other_node:\n  ros__parameters: {a: 1}\n')
    with pytest.raises(ParameterError, match='gait_planner'):
        load_params(bad)


def test_hip_offsets_must_lie_within_half_a_step_where_they_are_used():
    with pytest.raises(ParameterError, match=r'step.length_m / 2\) = \(0, 0.125\) \(hip.mode '
                                             r'offsets\)'):
        GaitParams().with_overrides({'hip.mode': 'offsets', 'hip.liftoff_offset_m': 0.2})
    # hip.mode zmp does not use them: a step shorter than twice the offsets is accepted
    assert GaitParams().with_overrides({'step.length_m': 0.18}).step.length_m == 0.18


def test_step_times_are_made_from_the_timing_once():
    timing = GaitParams().with_overrides({'timing.double_support_s': 0.2,
                                          'timing.apex_time_s': 0.55,
                                          'timing.step_period_s': 1.1,
                                          'timing.contact_overlap_s': 0.0}).timing
    times = StepTimes.of(timing)
    assert times.knots_s == (0.0, 0.2, 0.55, 1.1, 1.1 + 0.2)
    assert times.contact_changes_s == (0.0, 0.2, 1.1, 1.1 + 0.2)
    assert times.single_support_middle_s == 0.5 * (1.1 + 0.2)
    assert times.start_s(3) == 3 * 1.1
    assert times.walk_duration_s(4) == 3 * 1.1 + 1.1 + 0.2
    assert (times.heel_off_s, times.foot_flat_s) == (0.0, times.end_s)


def test_the_contact_overlap_moves_heel_off_and_foot_flat_inside_the_window():
    """SPEC 16: heel-off at the overlap, foot flat the overlap before the window ends."""
    timing = GaitParams().with_overrides({'timing.contact_overlap_s': 0.04}).timing
    times = StepTimes.of(timing)
    assert times.heel_off_s == 0.04 and times.foot_flat_s == pytest.approx(0.9 + 0.15 - 0.04)
    assert times.knots_s == (0.04, 0.15, 0.5, 0.9, times.foot_flat_s)
    assert times.contact_changes_s == (0.0, 0.04, 0.15, 0.9, times.foot_flat_s, 0.9 + 0.15)
    assert times.walk_duration_s(2) == 0.9 + 0.9 + 0.15   # the window does not change
    for bad in (0.15, 0.2, -0.01):
        with pytest.raises(ParameterError, match='timing.contact_overlap_s'):
            GaitParams().with_overrides({'timing.contact_overlap_s': bad})


def test_no_module_but_the_parameter_model_reads_the_raw_timing_fields():
    # The phase times have one home (StepTimes): the others take them from there.
    raw = {'double_support_s', 'apex_time_s', 'step_period_s', 'contact_overlap_s'}
    readers = sorted(
        p.relative_to(PACKAGE).as_posix() for p in PACKAGE.rglob('*.py')
        if any(isinstance(node, ast.Attribute) and node.attr in raw
               for node in ast.walk(ast.parse(p.read_text(encoding='utf-8')))))
    assert readers == ['core/params.py', 'core/phases.py']


def test_zmp_tolerance_of_a_params_file_is_read_as_min_margin_with_one_warn(tmp_path, capsys):
    """Second-release files and bags load: zmp.tolerance_m t is zmp.min_margin_m = -t."""
    path = tmp_path / 'old.yaml'
    path.write_text('gait_planner:\n  ros__parameters:\n    zmp:\n      tolerance_m: 0.004\n')
    assert load_params(str(path)).zmp.min_margin_m == -0.004
    err = capsys.readouterr().err.splitlines()
    assert err == ['WARN: zmp.tolerance_m is replaced by zmp.min_margin_m: zmp.tolerance_m = '
                   '0.004 is read as zmp.min_margin_m = -0.004']
    both = load_params(str(path), ['zmp.min_margin_m:=0.002'])
    assert both.zmp.min_margin_m == 0.002 and '(but zmp.min_margin_m is given: 0.002 holds)' in \
        capsys.readouterr().err
    with pytest.raises(ParameterError, match='zmp.tolerance_m'):
        GaitParams.from_mapping({'zmp.tolerance_m': 'wide'})
