"""
Parameter fuzzing through the real rcl_interfaces services of a running node (issue 5).

A seeded generator (hypothesis does not drive another process well) sends well over 1000
updates, valid and hostile, singly, in batches (``set_parameters``: rclpy applies them one by
one, each through the on-set callback) and atomically (``set_parameters_atomically``: one
callback for all). A model of the node's parameters predicts every answer with the core's own
validation (``GaitParams.from_mapping``): each refusal must name its parameter in the
``name = value: rule`` form, each accepted update must be visible in the next plan (the
returned hip path and the streamed setpoints equal a walk re-planned here from the model),
read-only parameters never change, the stream never stops and the node never dies.
"""

import math
import os
import random
import time

from biped_gait_planner.core.errors import ParameterError, PlanningError
from biped_gait_planner.core.legs import JOINT_NAMES
from biped_gait_planner.core.params import GaitParams, PARAMETER_SPECS
from biped_gait_planner.core.planner import plan_walk
from biped_gait_planner.core.walk import CARTESIAN_CHANNELS
from biped_gait_planner.ros.node import RESPONSE_INTERVAL_S
from harness.node import caught_up
from harness.param_fuzz import predict_update, random_update, READ_ONLY, ROS_KIND, UNDECLARED
from harness.reliability import (Client, NODE, param_msg, Services, stamp_ns, start_node,
                                 stop_node, value_of, wait_for)
from nav_msgs.srv import GetPlan
import numpy as np
import pytest
from rcl_interfaces.srv import GetParameters, SetParameters, SetParametersAtomically
from sensor_msgs.msg import JointState

#: Fixed in CI (reproducible); ``BIPED_FUZZ_SEED=N make pytest`` explores other sequences.
SEED = int(os.environ.get('BIPED_FUZZ_SEED', '20260505'))
UPDATES = 1100
PLAN_EVERY = 30
RATE_HZ = 200.0
HIP_X = CARTESIAN_CHANNELS.index('hip_x')


# ----------------------------------------------------------------------------- the node
@pytest.fixture(scope='module')
def node(ros_env_module, tmp_path_factory):
    bags = tmp_path_factory.mktemp('bags')
    log = tmp_path_factory.mktemp('node_log') / 'node.log'
    proc = start_node(ros_env_module, {'stream.rate_hz': RATE_HZ, 'walk.num_steps': 2,
                                       'walk.plan_on_startup': False,
                                       'record.directory': str(bags)}, log)
    client = Client(ros_env_module, 'param_fuzz_client')
    services = Services(client)
    cart = client.subscribe(JointState, f'{NODE}/setpoints', 5000)
    joints = client.subscribe(JointState, f'{NODE}/joint_setpoints', 5000)
    ok = client.wait_for_publishers([f'{NODE}/setpoints'])
    if not ok:
        proc.kill()
        pytest.fail('node did not start: ' + log.read_text()[-3000:])
    yield {'proc': proc, 'client': client, 'services': services, 'cart': cart, 'joints': joints,
           'log': log}
    stop_node(proc, client)


def _get_all(services):
    names = [s.name for s in PARAMETER_SPECS]
    res, _ = services.call(GetParameters, 'get_parameters', GetParameters.Request(names=names))
    return {name: value_of(v) for name, v in zip(names, res.values)}


def _local_plan(params, prev, stamp, goal_x):
    """Re-plan here what the node must have planned from ``prev``; return (plan, error)."""
    try:
        if prev is None:
            return plan_walk(params, start_x_m=-1.0, goal_x_m=goal_x), None
        plan, start_ns, _ = prev
        t = (stamp - start_ns) * 1e-9
        # The request's goal y is 0: a 3D walk whose feet a hip width change left off the x
        # axis side-steps back to it (the node passes the y only then: 1 nm is on the axis).
        if t < plan.duration_s - 1e-9:
            boundary = plan.boundary_state(t - 1e-6)
            assert boundary is not None and abs(boundary.time_s - t) < 1e-6, (t, boundary)
            feet_y = (boundary.rear.y_m, boundary.front.y_m)
            middle = 0.0 if None in feet_y else 0.5 * (feet_y[0] + feet_y[1])
            side = {'goal_y_m': 0.0} if _off_axis(params, middle, goal_x) else {}
            return plan_walk(params, start=boundary, goal_x_m=goal_x, **side), None
        final = plan.sample(np.array([plan.duration_s])).position[0]
        final_y = float(final[-1]) if plan.lateral is not None else 0.0
        side = ({'start_y_m': final_y} if abs(final_y) > 1e-9 else {}) | (
            {'goal_y_m': 0.0} if _off_axis(params, final_y, goal_x) else {})
        return plan_walk(params, start_x_m=float(final[HIP_X]), goal_x_m=goal_x, **side), None
    except Exception as exc:  # noqa: B902 - whatever the core raises, the node must refuse
        return None, exc


def _off_axis(params, y_m, goal_x):
    """Return whether the node plans a 3D walk from ``y_m`` back to the request's y = 0."""
    return params.walk.lateral and goal_x is not None and abs(y_m) > 1e-9


def _stamps(prev, times):
    """Return the stamps of walks continuing ``prev`` at ``times``, and one after it stands."""
    plan, start_ns, _ = prev
    return [start_ns + int(round(t * 1e9)) for t in list(times) + [plan.duration_s + 1.0]]


def _takeover_stamps(prev):
    """
    Return the stamps at which the node may start a walk that continues ``prev``.

    They are its step boundaries but the last swing's (a takeover there that cannot be planned
    lets the walk stand first), and one after it stands. Of the boundaries in stride, which
    differ little (the walk's steps are alike), the first and the last two are taken.
    """
    times = list(prev[0].boundary_times_s()[:-1])
    return _stamps(prev, times[:3] + times[max(3, len(times) - 2):])


def _next_goal(state):
    """
    Return a goal 0.8 m ahead of the hip streamed now, and 0.2 m or more past the last one.

    The walks stay short, wherever the stream is when the request comes (a goal moved on by a
    fixed distance per request would leave the walk behind it, and a walk of 60 steps).
    """
    if state['prev'] is None:
        return state['goal_x'] + 0.8
    plan, start_ns, _ = state['prev']
    t = min(max((time.time_ns() - start_ns) * 1e-9, 0.0), plan.duration_s)
    hip_x = float(plan.sample_cartesian(np.array([t]))[0][0, HIP_X])
    return round(max(state['goal_x'] + 0.2, hip_x + 0.8), 3)


def _plannable(rng, current, initial, prev, goal_x):
    """
    Return values back at ``initial`` except up to three fuzzed ones, valid together.

    Valid means the node can plan the request to ``goal_x`` with them wherever it continues
    ``prev``, the walk it streams (None: it stands at x = -1): at each step boundary the
    node may take over at, and after that walk stands. Fuzzed values that make the walk
    infeasible there (a long double support, a short foot, offsets of another hip.mode taking
    over a walk in stride, ...) are dropped first, so most requests are valid ones and the
    plans compared are many; when none is left the request is sent anyway (its refusal must
    then be one the model gives too).
    """
    changed = [n for n in current if current[n] != initial[n] and n != 'stream.autostart']
    keep = rng.sample(changed, min(3, len(changed)))
    stamps = [0] if prev is None else _takeover_stamps(prev)
    while True:
        candidate = dict(initial)
        candidate.update({n: current[n] for n in keep})
        candidate['stream.autostart'] = True
        try:
            params = GaitParams.from_mapping(candidate)
            for stamp in stamps:
                _, err = _local_plan(params, prev, stamp, goal_x)
                if err is not None:
                    raise err
            return candidate, keep
        except (ParameterError, PlanningError):
            if not keep:
                return candidate, keep
            keep.pop()


def _model_refusals(params, prev, sent_ns, goal_x):
    """
    Return the reasons the model refuses the request for, from each state the node may use.

    That is every boundary after ``sent_ns`` of the walk streamed and of the (up to 3) walks
    before it that it may have replaced, and standing after each, as ``_check_plan`` looks.
    """
    reasons, base = set(), prev
    for _ in range(4):
        if base is None:
            break
        for stamp in _stamps(base, base[0].boundary_times_s()):
            if stamp >= sent_ns:
                _, err = _local_plan(params, base, stamp, goal_x)
                if err is not None:
                    reasons.add(str(err))
        base = base[2]
    return reasons


def _refusals(log):
    """Return the reasons of the ~/plan refusals the node has logged."""
    return [ln[ln.index(' rejected: ') + 11:] for ln in log.read_text().splitlines()
            if '~/plan (' in ln and ' rejected: ' in ln]


def _transient_refusals(log):
    text = log.read_text()
    return text.count(' rejected: busy') + text.count('boundary passed while planning')


def _check_plan(node, current, state):
    """Plan through ~/plan and compare with the walk re-planned from the model."""
    services = node['services']
    goal_x = _next_goal(state)
    target, keep = _plannable(state['rng'], current, state['initial'], state['prev'], goal_x)
    kinds = {s.name: ROS_KIND[s.kind] for s in PARAMETER_SPECS}
    msgs = [param_msg(n, v, kinds[n]) for n, v in target.items() if current[n] != v]
    if msgs:
        res, _ = services.call(SetParametersAtomically, 'set_parameters_atomically',
                               SetParametersAtomically.Request(parameters=msgs))
        assert res.result.successful, res.result.reason
    current.clear()
    current.update(target)
    state['kept'] += len(keep)
    params = GaitParams.from_mapping(current)
    req = GetPlan.Request()
    req.start.pose.position.x = -1.0
    req.goal.pose.position.x = goal_x
    req.start.pose.orientation.w = req.goal.pose.orientation.w = 1.0
    # An answer `busy` (the previous walks' topics or bags still being written) or `the
    # takeover boundary passed while planning` (a loaded machine) is retried, as a client
    # would, for up to 20 s: the request was valid.
    deadline = time.monotonic() + 20.0
    sent_ns = time.time_ns()
    while True:
        retried = _transient_refusals(node['log'])
        logged = len(_refusals(node['log']))
        res, _ = services.call(GetPlan, 'plan', req, timeout=30.0)
        path = res.plan
        if path.poses or time.monotonic() > deadline \
                or _transient_refusals(node['log']) == retried:
            break
        state['busy'] = state.get('busy', 0) + 1
        time.sleep(0.3)
    if not path.poses:
        # The node could not plan: its reason must be one the model gives too, planning the
        # request from a state the node may have continued (from x = -1 before any walk).
        assert wait_for(lambda: len(_refusals(node['log'])) > logged, 10.0), \
            'an empty path, and no refusal logged'
        reason = _refusals(node['log'])[logged]   # this request's
        if 'takeover boundary passed' in reason or reason.startswith('busy'):
            state['transient'] = state.get('transient', 0) + 1
        elif state['prev'] is None:
            _, err = _local_plan(params, None, 0, goal_x)
            assert err is not None, 'the node refused a walk that the model plans'
            assert str(err) == reason, (str(err), reason)
        else:
            model = _model_refusals(params, state['prev'], sent_ns, goal_x)
            assert reason in model, (reason, model)
        state['refused'] += 1
        return
    stamp = stamp_ns(path)
    got = np.array([[p.pose.position.x, p.pose.position.z] for p in path.poses])
    got_pitch = np.array([2.0 * math.atan2(p.pose.orientation.y, p.pose.orientation.w)
                          for p in path.poses])
    # The node continues the streamed walk, or the one before it if that one had not started
    # when the request came (a newer request replaces a walk that has not started): the path
    # must equal the walk re-planned here from one of these.
    candidates, base, replaced = [], state['prev'], []
    while base is not None and len(candidates) < 4:
        if stamp > base[1]:
            candidates.append(base)
        else:
            replaced.append(base[1])  # it would start after this one: replaced
        base = base[2]
    errors = []
    for base in candidates or [None]:
        local, err = _local_plan(params, base, stamp, goal_x)
        if err is not None:
            errors.append(repr(err))
            continue
        t, xyz, pitch, _ = local.paths(interval_s=RESPONSE_INTERVAL_S)['hip']
        if got.shape == (len(t), 2) and np.allclose(got, xyz[:, [0, 2]], atol=1e-9, rtol=0) \
                and np.allclose(got_pitch, pitch, atol=1e-9, rtol=0):
            break
        errors.append(f'path differs by {np.abs(got - xyz[:, [0, 2]]).max()}'
                      if got.shape == (len(t), 2) else f'{len(got)} poses, not {len(t)}')
    else:
        pytest.fail(f'the plan matches no walk re-planned from the model: {errors}')
    if base is not None:  # the walks between base and this one never started
        replaced += [c[1] for c in candidates[:candidates.index(base)]]
    state['segments'] = [s for s in state['segments'] if s[0] not in replaced]
    state['segments'].append((stamp, local, params.stream.rate_hz))
    state['prev'] = (local, stamp, base)
    state['goal_x'] = goal_x
    state['checked'] += 1


def test_parameter_fuzzing_through_the_services(node):
    rng = random.Random(SEED)
    services, cart, proc = node['services'], node['cart'], node['proc']
    current = _get_all(services)
    GaitParams.from_mapping(current)  # the node starts valid
    counts = {'updates': 0, 'accepted': 0, 'rejected': 0, 'single': 0, 'batched': 0,
              'atomic': 0, 'read_only': 0}
    state = {'prev': None, 'goal_x': -1.0, 'segments': [], 'checked': 0, 'refused': 0,
             'kept': 0, 'initial': dict(current), 'rng': random.Random(SEED + 1)}
    next_plan = 0
    while counts['updates'] < UPDATES:
        if counts['updates'] >= next_plan:
            _check_plan(node, current, state)
            next_plan += PLAN_EVERY
        mode = rng.random()
        size = 1 if mode < 0.55 else rng.randint(2, 5)
        updates = [random_update(rng, current) for _ in range(size)]
        msgs = [param_msg(n, v, k) for n, v, k in updates]
        if mode < 0.85:
            counts['single' if size == 1 else 'batched'] += 1
            res, _ = services.call(SetParameters, 'set_parameters',
                                   SetParameters.Request(parameters=msgs))
            assert len(res.results) == size
            for (name, value, kind), result in zip(updates, res.results):
                ok, reason, new, decider = predict_update(current, [(name, value, kind)])
                _check_result(result, ok, reason, decider, [name], (name, value, kind))
                current = new
                counts['accepted' if ok else 'rejected'] += 1
                counts['read_only'] += name in READ_ONLY
        else:
            counts['atomic'] += 1
            res, _ = services.call(SetParametersAtomically, 'set_parameters_atomically',
                                   SetParametersAtomically.Request(parameters=msgs))
            ok, reason, new, decider = predict_update(current, updates)
            _check_result(res.result, ok, reason, decider, [u[0] for u in updates], updates)
            current = new
            counts['accepted' if ok else 'rejected'] += size if ok else 1
            counts['read_only'] += sum(u[0] in READ_ONLY for u in updates)
        counts['updates'] += size
        assert proc.poll() is None, 'the node died'
    _check_plan(node, current, state)
    # Rejected updates changed nothing: the node holds exactly the model's values.
    final = _get_all(services)
    for name, value in current.items():
        assert final[name] == pytest.approx(value, nan_ok=False) if isinstance(value, float) \
            else final[name] == value, name
    assert counts['updates'] >= 1000 and counts['accepted'] > 300 and counts['rejected'] > 300
    assert counts['batched'] > 50 and counts['atomic'] > 50 and counts['read_only'] > 20
    refusals = _refusals(node['log'])
    # The values sent are valid wherever the node continues its walk: >= 80% are planned (the
    # others are refusals the model gives too, for a walk it did not expect the node to continue).
    requests = state['checked'] + state['refused']
    assert state['checked'] >= 15 and state['checked'] >= 0.8 * requests \
        and state['kept'] >= 20, (state['checked'], requests, state['kept'], refusals[-12:])
    # Every refusal is one the planner names (a feasibility or parameter rule), none a crash.
    assert not [r for r in refusals if 'the planner failed (' in r], refusals
    _check_stream(node['client'], cart, node['joints'], state['segments'],
                  node['log'].read_text()[-6000:])
    assert proc.poll() is None
    print('param fuzz', counts, 'plans checked', state['checked'], 'refused', state['refused'],
          'busy retried', state.get('busy', 0), 'transient', state.get('transient', 0),
          'fuzzed values in checked plans', state['kept'], 'refusals', refusals)


def _check_result(result, ok, reason, decider, names, what):
    assert result.successful == ok, (what, result.reason)
    if ok:
        return
    assert any(name in result.reason for name in names), (what, result.reason)
    if reason is not None:
        assert result.reason == reason, what
        return
    assert f'{decider} = ' in result.reason, (what, result.reason)
    if decider in UNDECLARED:
        assert 'undeclared' in result.reason, result.reason
    else:
        assert result.reason.startswith(f'{decider} = '), (what, result.reason)
    if decider in READ_ONLY:
        assert 'read-only' in result.reason, result.reason


def _differ(got, expect):
    """Return where a streamed value is off the plan: beyond 1e-9 (1 + |planned|)."""
    return np.abs(got - expect) > 1e-9 * (1.0 + np.abs(expect))


def _check_stream(client: Client, cart: list, joints: list, segments: list,
                  log_tail: str = '') -> None:
    """
    Every sample arrived, on its walk's grid, and equals the re-planned walk.

    Compared at the received stamps: the Cartesian positions and velocities of
    ``~/setpoints`` and the joint positions and velocities of ``~/joint_setpoints`` (the
    streamed JointStates carry no effort: no accelerations are streamed).
    """
    assert wait_for(lambda: len(cart) > 0, 5.0)
    # The joint sample of the last ~/setpoints sample copied may still be on its way: wait.
    msgs, received_joints = caught_up(client, cart, joints)
    by_stamp = {stamp_ns(m): m for m in received_joints}
    stamps = np.array([stamp_ns(m) for m in msgs], dtype=np.int64)
    assert np.all(np.diff(stamps) > 0), 'a sample was sent twice or out of order'
    starts = [s for s, _, _ in segments]
    checked = compared = 0
    for i, (start, plan, rate) in enumerate(segments):
        end = starts[i + 1] if i + 1 < len(starts) else stamps[-1] + 1
        sel = np.flatnonzero((stamps >= start) & (stamps < end))
        if len(sel) < 2:
            continue
        seg_stamps = stamps[sel]
        assert seg_stamps[0] == start, 'the first sample of a walk is missing'
        d = np.diff(seg_stamps)
        assert np.all(np.abs(d - 1e9 / rate) <= 1.0), f'gap in walk {i} at {rate} Hz'
        pick = sel[np.linspace(0, len(sel) - 1, min(len(sel), 25)).astype(int)]
        t = (stamps[pick] - start) * 1e-9
        planned = plan.sample(t)  # clamped: standing after the walk, zero velocity
        expect = planned.position
        got = np.array([msgs[j].position for j in pick])
        where = (f'walk {i} of {len(segments)} (first stamp {start}, {rate:g} Hz, '
                 f'{plan.num_steps} steps, {plan.duration_s:.4f} s, {len(sel)} samples '
                 f'streamed)')
        bad = _differ(got, expect)
        channels = sorted({CARTESIAN_CHANNELS[c] for c in np.flatnonzero(bad.any(axis=0))})
        assert not bad.any(), (
            f'{where}: sample(s) at t = {sorted(set(np.round(t[np.any(bad, axis=1)], 6)))} s '
            f'differ in {channels} '
            f'by up to {np.abs(got - expect).max():.3g}; got {got[np.any(bad, axis=1)]!r}, '
            f'planned {expect[np.any(bad, axis=1)]!r}; the node log ends:\n{log_tail}')
        joint_msgs = [by_stamp.get(int(stamps[j])) for j in pick]
        missing = [int(stamps[j]) for j, m in zip(pick, joint_msgs) if m is None]
        assert not missing, f'{where}: no ~/joint_setpoints at the stamps {missing}'
        for topic, field, got, expect, names in (
                ('setpoints', 'velocity', [msgs[j].velocity for j in pick], planned.velocity,
                 CARTESIAN_CHANNELS),
                ('joint_setpoints', 'position', [m.position for m in joint_msgs],
                 planned.joint_position, JOINT_NAMES),
                ('joint_setpoints', 'velocity', [m.velocity for m in joint_msgs],
                 planned.joint_velocity, JOINT_NAMES)):
            got = np.array(got)
            assert got.shape == expect.shape, (where, topic, field, got.shape)
            bad = _differ(got, expect)
            if bad.any():
                r, c = np.argwhere(bad)[0]
                pytest.fail(
                    f'{where}: ~/{topic} {field} of {names[c]} at t = {t[r]:.6f} s is '
                    f'{got[r, c]!r}, the plan {expect[r, c]!r} ({int(bad.sum())} values off, '
                    f'up to {np.abs(got - expect).max():.3g})')
            compared += got.size
        checked += 1
    # Every walk that streamed was compared (the newest may not have started yet).
    assert checked >= len(segments) - 1, (checked, len(segments))
    assert compared >= checked * 2 * (9 + 6 + 6), (compared, checked)
    # Between walks: the takeover sample follows the last old one by at most one period.
    for i in range(1, len(starts)):
        j = int(np.searchsorted(stamps, starts[i]))
        if 0 < j < len(stamps) and stamps[j] == starts[i]:
            assert stamps[j] - stamps[j - 1] <= 1e9 / segments[i - 1][2] + 1
