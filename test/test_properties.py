"""
Property tests over the parameter space.

Accepted parameter sets plan finite, continuous walks; rejected ones name their parameter.
"""

import re

from biped_gait_planner.core.errors import ParameterError, PlanningError
from biped_gait_planner.core.params import GaitParams, SPEC_BY_NAME
from biped_gait_planner.core.planner import plan_walk
from hypothesis import example, given, HealthCheck, settings, strategies as st
import numpy as np

FLOATS = {
    'timing.double_support_s': (0.05, 0.3), 'timing.apex_time_s': (0.2, 0.8),
    'timing.step_period_s': (0.6, 1.4), 'foot.toe_off_angle_rad': (0.0, 0.7),
    'foot.heel_strike_angle_rad': (0.0, 0.7), 'swing.apex_x_m': (0.1, 0.4),
    'swing.apex_height_m': (0.1, 0.2), 'step.length_m': (0.15, 0.32),
    'hip.liftoff_offset_m': (0.02, 0.15), 'hip.touchdown_offset_m': (0.02, 0.15),
    'hip.min_height_m': (0.55, 0.63), 'hip.max_height_m': (0.58, 0.66),
}

overrides = st.fixed_dictionaries(
    {name: st.floats(lo, hi, allow_nan=False) for name, (lo, hi) in FLOATS.items()},
    optional={'walk.method': st.sampled_from([1, 2, 3]),
              'walk.contact': st.sampled_from(['pivot', 'knots']),
              'walk.num_steps': st.integers(1, 4),
              'zmp.model': st.sampled_from(['point', 'multibody'])})


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(overrides)
@example({'foot.toe_off_angle_rad': 0.0, 'timing.double_support_s': 0.0625,
          'hip.liftoff_offset_m': 0.0625, 'hip.touchdown_offset_m': 0.0625})
@example({})  # Table I: reaches the sampling checks below
def test_accepted_parameters_plan_finite_continuous_walks(values):
    try:
        params = GaitParams().with_overrides(values)
    except ParameterError as exc:
        assert exc.name in SPEC_BY_NAME
        assert str(exc).startswith(exc.name + ' = ')
        return
    try:
        plan = plan_walk(params)
    except (ParameterError, PlanningError) as exc:
        # The refusal names a parameter or the step that fails.
        assert exc.name in SPEC_BY_NAME or re.search(r'\bstep \d+', str(exc)), str(exc)
        return
    t = plan.grid(200.0)
    s = plan.sample(t)
    for array in (s.position, s.velocity, s.acceleration, s.joint_position, s.joint_velocity,
                  s.zmp_x_m):
        assert np.isfinite(array).all()
    # A continuous quantity changes by about 2 eps times its derivative across a time, a jump
    # by its size: shrinking eps tenfold must shrink the change about tenfold.
    events = plan.event_times()
    wide, narrow = plan.jumps(events, 1e-7), plan.jumps(events, 1e-8)
    names = ['position', 'velocity', 'joint_position', 'joint_velocity']
    if params.walk.method == 3:
        names += ['acceleration', 'joint_acceleration']
    for name in names:
        assert narrow[name] < 0.2 * wide[name] + 1e-6, name
    np.testing.assert_allclose(s.velocity[[0, -1]], 0.0, atol=1e-9)


@settings(max_examples=80, deadline=None)
@given(st.sampled_from(sorted(FLOATS)), st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=3), st.booleans()))
def test_rejected_values_name_their_parameter(name, value):
    try:
        GaitParams().with_overrides({name: value})
    except ParameterError as exc:
        assert exc.name in SPEC_BY_NAME and str(exc).startswith(exc.name + ' = ')
    else:
        assert isinstance(value, float) and np.isfinite(value)
