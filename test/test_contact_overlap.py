"""
The contact schedule with room (SPEC 16, ``timing.contact_overlap_s``).

The stepping foot lifts its heel ``overlap`` after the swing starts and is flat ``overlap``
before its window ends, so the rear heel lifts after the front heel strikes and the front foot
is flat before the rear toe leaves: the support never pinches to one edge of one foot. With 0
the walk is the paper's (with the paper's landing, swing.landing_height_m 0: PAPER_SCHEDULE),
sample for sample as it was planned before the overlap existed.
"""

from pathlib import Path

from biped_gait_planner.core.errors import PlanningError
from biped_gait_planner.core.params import load_params, PAPER_SCHEDULE
from biped_gait_planner.core.planner import plan_walk
from biped_gait_planner.core.stability import contact_points, support
from biped_gait_planner.core.walk import BoundaryState
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
TABLE1 = ROOT / 'config' / 'table1.yaml'
GOLDEN = ROOT / 'test' / 'data' / 'paper_schedule_walks.npz'
#: The cases of test/data/make_paper_schedule_walks.py (it runs on the code before the overlap).
CASES = {'sagittal': ['walk.lateral:=false'],
         'sagittal_stairs': ['walk.lateral:=false', 'terrain.type:=stairs', 'walk.num_steps:=4'],
         'sagittal_method2': ['walk.lateral:=false', 'walk.method:=2'],
         'lateral': ['walk.lateral:=true']}
OVERLAP_S = 0.02   # the default
#: The golden walks were made on another machine: there the old code's sagittal hip differs
#: from its own walks here by up to 2.1e-14 m (2.1e-12 m/s^2), the linear algebra's kernels
#: summing in another order. Made here by the old code, they are equal bit for bit to this
#: code's (checked when the file was last made); across machines they agree to this (m, rad).
GOLDEN_ATOL = 1e-10


#: The paper's walks touch the edge of the support: planned as before the gate, 5 mm outside,
#: and their swings land as the paper's (core.params.PAPER_SCHEDULE).
PAPER_ARGS = [f'{name}:={value}' for name, value in PAPER_SCHEDULE.items()
              if name != 'timing.contact_overlap_s']


def _params(overlap_s, *overrides):
    gate = PAPER_ARGS if overlap_s == 0.0 else []
    return load_params(str(TABLE1), [f'timing.contact_overlap_s:={overlap_s}', *gate,
                                     *overrides])


@pytest.mark.parametrize('lateral', [False, True])
def test_the_default_gate_refuses_the_paper_s_schedule_naming_the_overlap(lateral):
    """The default walk has room; without the overlap the refusal says why there is none."""
    flag = f'walk.lateral:={str(lateral).lower()}'
    assert plan_walk(load_params(str(TABLE1), [flag])).min_margin_m >= 0.015
    with pytest.raises(PlanningError, match=r'step \d+: .*ZMP .* at t = [\d.]+ s '
                       r'\(zmp.min_margin_m = 0.01; with timing.contact_overlap_s = 0, the '
                       r"paper's schedule, the support pinches to one edge"):
        plan_walk(load_params(str(TABLE1), [flag, 'timing.contact_overlap_s:=0']))


@pytest.mark.parametrize('name', sorted(CASES))
def test_no_overlap_is_the_walk_planned_before_the_overlap_existed(name):
    golden = np.load(GOLDEN)
    plan = plan_walk(_params(0.0, *CASES[name]))
    t = golden[name + '_t']
    s = plan.sample(t)
    columns = [plan.channels.index(c) for c in golden[name + '_channels']]
    for field in ('position', 'velocity', 'acceleration', 'joint_position', 'zmp_x_m'):
        if name + '_' + field not in golden.files:
            continue
        got = getattr(s, field)
        got = got[:, columns] if field in ('position', 'velocity', 'acceleration') else got
        np.testing.assert_allclose(got, golden[name + '_' + field], rtol=0.0,
                                   atol=GOLDEN_ATOL, err_msg=field)


@pytest.fixture(scope='module')
def overlapped():
    """Return the sagittal walk with the overlap and its samples at 1 kHz."""
    plan = plan_walk(_params(OVERLAP_S, 'walk.lateral:=false'))
    t = plan.grid(1000.0)
    t = t[t <= plan.duration_s]
    return plan, plan.sample(t)


def test_the_stepping_foot_rests_flat_until_heel_off_and_after_foot_flat(overlapped):
    plan, _ = overlapped
    times = plan.step_times
    assert (times.heel_off_s, times.foot_flat_s) == (OVERLAP_S,
                                                     pytest.approx(times.end_s - OVERLAP_S))
    for s in range(1, plan.num_swings - 1):
        foot = plan.swing_feet[s]
        t0 = plan.swing_start_s[s]
        rest = np.concatenate([t0 + np.linspace(0.0, OVERLAP_S, 7, endpoint=False),
                               t0 + np.linspace(times.foot_flat_s, times.end_s, 7)])
        x = plan.sample(rest)
        col = 3 * foot
        assert np.abs(x.velocity[:, col:col + 3]).max() < 1e-9, s   # ankle x, z, pitch
        assert np.abs(x.position[:, col + 2]).max() < 1e-12, s       # flat on level ground
        lo, hi = (v for v in contact_points(plan, rest, x.position)[foot][::2])
        feet = plan.params.foot
        np.testing.assert_allclose(hi - lo, feet.heel_length_m + feet.toe_length_m)
        # Just after heel-off the foot rolls over its toe: its contact is the toe alone.
        after = np.array([t0 + OVERLAP_S + 0.01])
        lo, hi = (v for v in contact_points(plan, after, plan.positions(after))[foot][::2])
        assert lo[0] == pytest.approx(hi[0]), s


@pytest.mark.parametrize('method', [1, 2, 3])
def test_the_feet_are_continuous_at_heel_off_and_foot_flat(method):
    # The feet alone are checked: the stop's ZMP of methods 1 and 2 is not feasible yet.
    plan = plan_walk(_params(OVERLAP_S, 'walk.lateral:=false', f'walk.method:={method}',
                             'walk.allow_infeasible:=true'))
    times = plan.step_times
    starts = plan.swing_start_s[1:-1]
    events = np.concatenate([starts + times.heel_off_s, starts + times.foot_flat_s])
    jumps = plan.jumps(events)
    assert jumps['position'] < 1e-6 and jumps['velocity'] < 1e-5, jumps
    if method == 3:   # C2: the accelerations too
        assert jumps['acceleration'] < 1e-3, jumps


def _shared_support_m(plan):
    """Return, per contact change, the length the supports just before and after share."""
    events = np.unique(np.round(plan.swing_start_s[:, None]
                                + np.array(plan.step_times.contact_changes_s), 9))
    events = events[(events > 0.0) & (events < plan.duration_s)]
    sides = []
    for t in (events - 1e-6, events + 1e-6):
        sup = support(contact_points(plan, t, plan.positions(t)))
        sides.append((sup.rear_x_m, sup.front_x_m))
    (lo0, hi0), (lo1, hi1) = sides
    return np.minimum(hi0, hi1) - np.maximum(lo0, lo1)


def test_the_support_never_pinches_to_one_edge(overlapped):
    """
    At every contact change the supports before and after share a stretch, not a point.

    The paper's schedule hands the support over at one point (the rear toe at heel strike,
    the front heel at toe-off), where the ZMP must be exactly: no margin is possible there.
    """
    plan, _ = overlapped
    feet = plan.params.foot
    gap = plan.params.step.length_m - feet.heel_length_m - feet.toe_length_m
    assert _shared_support_m(plan).min() >= min(gap, feet.heel_length_m + feet.toe_length_m) \
        - 1e-6
    paper = plan_walk(_params(0.0, 'walk.lateral:=false'))
    assert _shared_support_m(paper).min() < 1e-5   # it pinches


def _exact_margin_m(plan):
    """
    Return the exact ZMP's distance inside the support at every 1 kHz sample of ``plan``.

    MuJoCo inverse dynamics of the URDF; the sagittal walk on its support line, the 3D walk
    in its support polygon (x and y).
    """
    from biped_gait_planner.core.lateral import polygon_outside
    from biped_gait_planner.sim.inverse import exact_zmp_on_support, exact_zmp_xy
    t = plan.grid(1000.0)
    t = t[t <= plan.duration_s]
    s = plan.sample(t)
    points = contact_points(plan, t, s.position)
    if plan.lateral is not None:
        return -polygon_outside(plan, points, s.position, *exact_zmp_xy(plan, t))
    return support(points).distance(exact_zmp_on_support(plan, t))


@pytest.mark.parametrize('lateral', [False, True])
def test_the_exact_zmp_keeps_15_mm_inside_the_support_at_every_sample(lateral):
    """Start and stop included; with the paper's schedule the same walks touch the edge."""
    flag = f'walk.lateral:={str(lateral).lower()}'
    assert _exact_margin_m(plan_walk(_params(OVERLAP_S, flag))).min() >= 0.015
    assert _exact_margin_m(plan_walk(_params(0.0, flag))).min() < 0.003


#: The other walks of the third release's contract (3D, Table I, 6 steps).
ROOM_CASES = {
    'method 2': ['walk.method:=2'],
    'stairs 4 x 4 cm': ['terrain.type:=stairs', 'terrain.num_stairs:=4',
                        'terrain.stair_height_m:=0.04'],
    'rough': ['terrain.type:=rough',
              'terrain.foothold_heights_m:=[0.0,0.0,0.01,-0.01,0.015,0.0,0.005,0.0]',
              'terrain.foothold_slopes_rad:=[0.0,0.0,0.05,-0.05,0.0,0.03,0.0,0.0]'],
    'box 5 cm': ['terrain.type:=obstacles', 'terrain.obstacles_m:=[0.6,0.05,0.05]'],
}


@pytest.mark.parametrize('name', sorted(ROOM_CASES) + ['takeover'])
def test_every_walk_of_the_contract_keeps_15_mm(name):
    if name == 'takeover':
        first = plan_walk(_params(OVERLAP_S, 'walk.num_steps:=10'))
        state = first.boundary_state(3.0)
        plan = plan_walk(first.params, goal_x_m=state.rear.x_m + 2.0, start=state)
    else:
        plan = plan_walk(_params(OVERLAP_S, 'walk.num_steps:=6', *ROOM_CASES[name]))
    margin = _exact_margin_m(plan)
    print(f'[contact overlap] {name}: exact margin {1e3 * margin.min():.1f} mm')
    assert margin.min() >= 0.015


def test_a_takeover_inherits_the_front_foot_s_flat_time(overlapped):
    plan, _ = overlapped
    state = plan.boundary_state(2.0)
    times = plan.step_times
    assert state.front_flat_s == pytest.approx(times.foot_flat_s - times.period_s)
    assert state.front_pivot is not None
    again = BoundaryState.from_mapping(state.to_mapping())
    assert again.front_flat_s == state.front_flat_s
    # The new walk lets the front foot finish its heel strike at the inherited time.
    takeover = plan_walk(_params(OVERLAP_S, 'walk.lateral:=false'),
                         goal_x_m=state.rear.x_m + 1.5, start=state)
    front = 1 - ('left', 'right').index(state.rear_foot)
    t = np.array([0.5 * state.front_flat_s, state.front_flat_s + 0.005])
    lo, hi = (v for v in contact_points(takeover, t, takeover.positions(t))[front][::2])
    assert lo[0] == pytest.approx(hi[0])                      # still on its heel
    feet = takeover.params.foot
    assert hi[1] - lo[1] == pytest.approx(feet.heel_length_m + feet.toe_length_m)  # flat
    old = plan.sample(state.time_s + t)
    new = takeover.sample(t)
    np.testing.assert_allclose(new.position[:, 3 * front:3 * front + 3],
                               old.position[:, 3 * front:3 * front + 3], atol=1e-12)
    no_overlap = plan_walk(_params(0.0, 'walk.lateral:=false')).boundary_state(2.0)
    assert no_overlap.front_flat_s is None and 'front_flat_s' not in no_overlap.to_mapping()
