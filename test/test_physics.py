"""
Walks a robot can walk (issue 11): the exact ZMP inside the support, and MuJoCo walks them.

The exact ZMP is MuJoCo's inverse dynamics of ``urdf/biped_sagittal.urdf`` for the planned
motion (the ground reaction the base joints need), taken on the support line, at every sample
of a 1 kHz grid; the planner's own figure is compared with it. Then ``simulate`` plays each
walk on the free planar robot.
"""

from biped_gait_planner.core.dynamics import Wrench, zmp_on_line
from biped_gait_planner.core.errors import PlanningError
from biped_gait_planner.core.footsteps import leaves_room
from biped_gait_planner.core.params import GaitParams, PAPER_SCHEDULE
from biped_gait_planner.core.planner import plan_walk
from biped_gait_planner.core.stability import contact_points, support
from biped_gait_planner.sim.inverse import base_reaction, inverse_robot, planned_state
import numpy as np
import pytest

#: These tests are of the sagittal walk (walk.lateral false) and its planar robot.
SAGITTAL = GaitParams().with_overrides({'walk.lateral': False})

TOLERANCE_M = 0.005

CASES = {
    'default': {},
    'method2': {'walk.method': 2},
    'stairs_4x4cm': {'terrain.type': 'stairs', 'terrain.stair_height_m': 0.04,
                     'terrain.num_stairs': 4},
    'box_5cm': {'terrain.type': 'obstacles', 'terrain.obstacles_m': [0.6, 0.05, 0.05]},
    'rough': {'terrain.type': 'rough',
              'terrain.foothold_heights_m': [0.0, 0.01, 0.02, 0.0, -0.01, 0.0, 0.01, 0.0],
              'terrain.foothold_slopes_rad': [0.0, 0.05, 0.0, -0.05, 0.0, 0.1, 0.0, 0.0]},
}


class Takeover:
    """What the node streams when a new plan takes over: ``old`` until ``new`` starts."""

    def __init__(self, old, new, at_s):
        self.old, self.new, self.at_s = old, new, at_s
        self.params, self.request = new.params, old.request
        self.channels, self.joint_names = new.channels, new.joint_names
        self.duration_s = at_s + new.duration_s
        self.ground = new.ground
        self.start_x_m, self.goal_x_m = old.start_x_m, new.goal_x_m
        starts = old.swing_start_s
        keep = starts < at_s - 1e-9
        # Swing s moves a foot from footholds[s]: the new walk's first two are the old one's
        # at the takeover, footholds[k] and [k + 1] after k swings kept.
        self.footholds = old.footholds[:int(keep.sum())] + new.footholds
        self.swing_start_s = np.concatenate([starts[keep], at_s + new.swing_start_s])
        self.swing_feet = tuple(np.asarray(old.swing_feet)[keep]) + new.swing_feet
        self.num_swings = len(self.swing_feet)

    def sample(self, t_s):
        """Sample the old walk before the takeover, the new one after it."""
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        a, b = self.old.sample(t), self.new.sample(t - self.at_s)
        late = t >= self.at_s
        fields = {name: np.where(late[:, None] if getattr(a, name).ndim == 2 else late,
                                 getattr(b, name), getattr(a, name))
                  for name in a.__dataclass_fields__
                  if name != 't_s' and getattr(a, name) is not None}
        return type(a)(t_s=t, **fields)


def _takeover():
    old = plan_walk(SAGITTAL)
    state = old.boundary_state(2.0)
    changed = SAGITTAL.with_overrides({'step.length_m': 0.23})
    return old, plan_walk(changed, goal_x_m=old.goal_x_m + 0.5, start=state), state.time_s


def _exact_zmp_outside(plan):
    """Return (largest distance outside the support, largest |planner - MuJoCo|) at 1 kHz."""
    t = plan.grid(1000.0)
    s = plan.sample(t)
    robot = inverse_robot()
    reaction = base_reaction(robot, *planned_state(robot, s))
    x_base, z_base = s.position[:, 6], s.position[:, 7]
    # the base joints' moment is about the pelvis origin: move it to the world origin
    wrench = Wrench(reaction[:, 0], reaction[:, 1],
                    reaction[:, 2] + z_base * reaction[:, 0] - x_base * reaction[:, 1])
    sup = support(contact_points(plan, t, s.position))
    zmp = zmp_on_line(wrench, sup.rear_x_m, sup.rear_z_m, sup.slope)
    outside = np.maximum(sup.rear_x_m - zmp, zmp - sup.front_x_m)
    return float(outside.max()), float(np.abs(zmp - s.zmp_x_m).max())


@pytest.mark.parametrize('case', sorted(CASES))
def test_exact_zmp_stays_in_the_support_at_1khz(case):
    plan = plan_walk(SAGITTAL.with_overrides(CASES[case]))
    assert plan.infeasibility is None
    outside_m, disagreement_m = _exact_zmp_outside(plan)
    assert outside_m <= TOLERANCE_M, f'{case}: {outside_m * 1e3:.2f} mm outside'
    assert disagreement_m < 1e-4   # the planner's exact ZMP is MuJoCo's


def test_exact_zmp_of_a_takeover_stays_in_the_support():
    old, new, at_s = _takeover()
    outside_m, disagreement_m = _exact_zmp_outside(new)
    assert outside_m <= TOLERANCE_M
    assert disagreement_m < 1e-4
    # the new walk starts where the old one is: C2 hip, hence a continuous ZMP
    a, b = old.at_time(at_s), new.at_time(0.0)
    assert abs(a.zmp_x_m[0] - b.zmp_x_m[0]) < 1e-9


def test_paper_offsets_are_refused_on_the_exact_model_and_planned_when_allowed():
    offsets = SAGITTAL.with_overrides({'hip.mode': 'offsets'})
    with pytest.raises(PlanningError) as info:
        plan_walk(offsets)
    text = str(info.value)
    assert text.startswith('step ') and 'mm' in text and 'ZMP' in text and 't = ' in text
    assert 'walk.allow_infeasible' in text
    plan = plan_walk(offsets.with_overrides({'walk.allow_infeasible': True}))
    assert plan.infeasibility is not None and plan.summary['feasible'] is False
    assert _exact_zmp_outside(plan)[0] > 0.05   # the 50-100 mm
    assert plan_walk(SAGITTAL).summary['feasible'] is True


def test_joint_limits_of_the_urdf_refuse_a_plan():
    # a very short double support: the ZMP leaves the support by metres; with the ZMP check
    # relaxed, the joints still turn faster than the URDF's 20 rad/s
    fast = SAGITTAL.with_overrides({'timing.double_support_s': 0.03, **PAPER_SCHEDULE})
    with pytest.raises(PlanningError, match=r'^step \d+: ZMP \d+ mm (behind|ahead of)'):
        plan_walk(fast)
    with pytest.raises(PlanningError, match=r'^step \d+: \w+_pitch turns at [\d.]+ rad/s .* '
                       r'above its URDF limit 20 rad/s'):
        plan_walk(fast.with_overrides({'zmp.min_margin_m': -10.0}))


def _walks(case):
    if case == 'takeover':
        return Takeover(*_takeover())
    return plan_walk(SAGITTAL.with_overrides(CASES[case]))


@pytest.mark.parametrize('case', sorted(CASES) + ['takeover'])
def test_mujoco_walks_it_without_falling(case):
    from biped_gait_planner.sim.simulate import simulate
    report = simulate(_walks(case))
    assert not report.fell, report.describe()
    assert report.base_x_error_m <= 0.030, report.describe()
    assert report.max_slip_m <= 0.010, report.describe()
    assert report.max_foot_rotation_rad <= 0.05, report.describe()
    print(f'\n[physics] {case}: ' + report.describe().replace('\n', '; '))


@pytest.mark.parametrize('margin_m', [0.0, 0.02, 0.03])
def test_zmp_keeps_the_margin_inside_the_stance_foot_away_from_contact_changes(margin_m):
    # (no margin in the reference: the gate lets the ZMP touch the edge)
    plan = plan_walk(SAGITTAL.with_overrides({'zmp.margin_m': margin_m, 'zmp.min_margin_m':
                                              min(margin_m - 0.005, 0.01)}))
    t = plan.grid(1000.0)
    s = plan.sample(t)
    points = contact_points(plan, t, s.position)
    single = np.isnan(points[0][0]) ^ np.isnan(points[1][0])
    events = (plan.swing_start_s[:, None] + np.array(plan.step_times.contact_changes_s)).ravel()
    away = np.abs(t[:, None] - events[None, :]).min(axis=1) > 0.08
    distance = support(points).distance(s.zmp_x_m)[single & away]
    assert distance.min() >= margin_m - 0.002


def test_mujoco_shows_the_papers_offsets_walk_falls():
    from biped_gait_planner.sim.simulate import simulate
    # (the paper's schedule: with the contact overlap the same offsets walk, 59 mm off)
    offsets = SAGITTAL.with_overrides({'hip.mode': 'offsets', 'walk.allow_infeasible': True,
                                       **PAPER_SCHEDULE})
    report = simulate(plan_walk(offsets))
    assert report.fell and report.fall_time_s < 6.45, report.describe()


def _clear_of_the_pinch(plan):
    """Return whether no step of ``plan`` is within PINCH_ROOM_M of heel + toe long."""
    x = [f.x_m for f in plan.footholds[1:]]
    return all(leaves_room(b - a, 0.16) for a, b in zip(x, x[1:]))


def test_steps_about_as_long_as_the_feet_leave_the_double_support_no_room():
    # Two steps of 0.16 m (heel + toe): the rear toe meets the front heel, the double support
    # is a few mm long, and the ZMP cannot cross it with its margin.
    pinched = plan_walk(SAGITTAL.with_overrides({'step.length_m': 0.16, 'walk.num_steps': 2,
                                                 'walk.allow_infeasible': True}))
    assert pinched.infeasibility is not None and 'double support' in pinched.infeasibility
    assert not _clear_of_the_pinch(pinched)


@pytest.mark.parametrize('goal_m', [0.32, 0.35, 0.5])
def test_a_short_walk_takes_steps_clear_of_the_pinch(goal_m):
    # 0.32 and 0.35 m in two equal steps would pinch: one step is set just longer than the
    # pinch and the other shorter; 0.5 m in two equal steps is clear already
    plan = plan_walk(SAGITTAL, goal_x_m=goal_m)
    assert plan.infeasibility is None and abs(plan.footholds[-1].x_m - goal_m) < 1e-12
    assert _clear_of_the_pinch(plan) and plan.num_steps == 2
    assert _exact_zmp_outside(plan)[0] <= TOLERANCE_M


def test_a_short_takeover_goal_takes_steps_clear_of_the_pinch():
    old = plan_walk(SAGITTAL, goal_x_m=6.0)
    state = old.boundary_state(old.swing_start_s[3])
    goal_m = state.front.x_m + 0.32  # two equal steps of 0.16 m would pinch
    plan = plan_walk(SAGITTAL, goal_x_m=goal_m, start=state)
    assert plan.infeasibility is None and _clear_of_the_pinch(plan)
    assert _exact_zmp_outside(plan)[0] <= TOLERANCE_M


def test_a_walk_that_no_steps_make_feasible_names_the_first_error():
    # 5 cm from standing: the sagittal robot has no lead-in to bring its ZMP over the stance
    # foot in time, with any of the step sequences tried
    with pytest.raises(PlanningError, match=r'step 1: ZMP only [\d.]+ mm inside the front end '
                                            r'of the single support'):
        plan_walk(SAGITTAL, goal_x_m=0.05)
