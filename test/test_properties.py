"""
Property tests over the parameter space.

Accepted parameter sets plan finite, continuous walks; rejected ones name their parameter. The
strategy draws mostly valid parameters, and at least half of the draws must reach the checks of
a planned walk (counted; a property that returned early on every refusal proved little).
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

#: Hypothesis draws edge values often: every float at random in its FLOATS range reaches the
#: checks in about 10 % of draws (the rest fail a rule between parameters or the leg reach).
wide = st.fixed_dictionaries(
    {name: st.floats(lo, hi, allow_nan=False) for name, (lo, hi) in FLOATS.items()})
OPTIONAL = {'walk.method': st.sampled_from([1, 2, 3]),
            'walk.contact': st.sampled_from(['pivot', 'knots']),
            'walk.num_steps': st.integers(1, 4),
            'zmp.model': st.sampled_from(['point', 'multibody'])}


@st.composite
def valid(draw):
    """
    Draw parameters that satisfy the rules between them, mostly plannable.

    The ranges of FLOATS (double support, period, apex time and hip offsets narrower), drawn
    in the order of the rules: the apex time 0.15 s past the double support and before the
    period, the apex x a share of the step's ankle travel, the apex height above the contact
    ankle heights, the hip heights ordered and low enough for the legs to reach. About 85 % of
    these draws plan (the others: ZMP or joint limits).
    """
    f = draw
    # Shorter double supports and periods are mostly refused (the ZMP leaves the feet).
    ds = f(st.floats(0.12, 0.25))
    period = f(st.floats(max(0.9, ds + 0.5), 1.4))
    # Steps of heel + toe +- footsteps.PINCH_ROOM_M (0.11-0.21 m) leave the double support no
    # room: a walk of walk.num_steps such steps is refused (a goal is walked with other steps).
    length = f(st.floats(0.21, 0.32))
    hip_min = f(st.floats(0.55, 0.6))
    return {
        'timing.double_support_s': ds, 'timing.step_period_s': period,
        'timing.apex_time_s': f(st.floats(ds + 0.15, min(0.8, period - 0.15))),
        'foot.toe_off_angle_rad': f(st.floats(0.0, 0.7)),
        'foot.heel_strike_angle_rad': f(st.floats(0.0, 0.7)),
        'step.length_m': length,
        'swing.apex_x_m': f(st.floats(0.35, 0.65)) * 2.0 * length,
        # above the heel-strike ankle (0.10 m) + swing.landing_height_m (0.02 m)
        'swing.apex_height_m': f(st.floats(0.125, 0.2)),
        'hip.liftoff_offset_m': f(st.floats(0.02, 0.1)),
        'hip.touchdown_offset_m': f(st.floats(0.02, 0.1)),
        'hip.min_height_m': hip_min,
        'hip.max_height_m': f(st.floats(hip_min, min(0.61, hip_min + 0.03))),
    }


@st.composite
def overrides(draw):
    """Mostly valid parameters (one draw in ten from the wide ranges), some optional ones."""
    values = draw(wide if draw(st.integers(0, 9)) == 0 else valid())
    for name, strategy in OPTIONAL.items():
        if draw(st.booleans()):
            values[name] = draw(strategy)
    return values


#: Outcomes of the draws of the property below (counted per run of the test).
OUTCOMES = {}
#: At least this share of the draws must reach the sampling checks (not refused).
MIN_CHECKED_SHARE = 0.5


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow],
          derandomize=True)  # the same draws every run: the share checked cannot flicker
@given(overrides())
@example({'foot.toe_off_angle_rad': 0.0, 'timing.double_support_s': 0.0625,
          'hip.liftoff_offset_m': 0.0625, 'hip.touchdown_offset_m': 0.0625})
@example({})  # Table I: reaches the sampling checks below
# A swing foot pitched past 90 degrees (knots contact): the five-joint 3D leg could not keep
# that sole level sideways and the plan was accepted with NaN ankle angles; the six-joint leg
# holds it, and the plan is refused on its exact ZMP, naming the step.
@example({'timing.double_support_s': 0.125, 'timing.step_period_s': 1.0,
          'foot.toe_off_angle_rad': 0.0, 'foot.heel_strike_angle_rad': 0.625,
          'swing.apex_x_m': 0.25, 'swing.apex_height_m': 0.125, 'hip.liftoff_offset_m': 0.0625,
          'hip.touchdown_offset_m': 0.0625, 'hip.min_height_m': 0.5625,
          'hip.max_height_m': 0.5625, 'walk.contact': 'knots'})
def _accepted_parameters_plan_finite_continuous_walks(values):
    OUTCOMES['draws'] = OUTCOMES.get('draws', 0) + 1
    try:
        params = GaitParams().with_overrides(values)
    except ParameterError as exc:
        assert exc.name in SPEC_BY_NAME
        assert str(exc).startswith(exc.name + ' = ')
        OUTCOMES['rejected'] = OUTCOMES.get('rejected', 0) + 1
        return
    try:
        plan = plan_walk(params)
    except (ParameterError, PlanningError) as exc:
        # The refusal names a parameter or the step that fails.
        assert exc.name in SPEC_BY_NAME or re.search(r'\bstep \d+', str(exc)), str(exc)
        OUTCOMES['refused'] = OUTCOMES.get('refused', 0) + 1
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
    OUTCOMES['checked'] = OUTCOMES.get('checked', 0) + 1


def test_accepted_parameters_plan_finite_continuous_walks():
    """Run the property; at least MIN_CHECKED_SHARE of its draws reach the checks."""
    OUTCOMES.clear()
    _accepted_parameters_plan_finite_continuous_walks()
    draws, checked = OUTCOMES.get('draws', 0), OUTCOMES.get('checked', 0)
    print(f'\nproperty draws: {OUTCOMES}')
    assert draws >= 80 and checked >= MIN_CHECKED_SHARE * draws, OUTCOMES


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
