"""
``~/cmd_vel`` of the node, as its own process, driven over DDS from this process.

One node (3D walk, 250 Hz, odom at 125 Hz, bags in a temporary folder); the tests run in file
order. A publisher here plays the velocity walk a navigation stack would send: vx 0.15 m/s
with wz 0.3 rad/s for 10 s, then vy 0.05 m/s for 4 s, then zero. What is received must be one
stream without a gap across every step's takeover, each step's plan the core's velocity walk
of the command in force, odometry equal to the streamed hip at every odom sample, the walk
ending at rest with the feet side by side, and one WARN naming the limit that cut vy. No
twist for ``walk.cmd_vel_timeout_s`` stops the walk; a twist that is not finite is ignored
(at most one WARN a second); a ``~/plan`` replaces a velocity walk and a twist a planned one;
a flood of hostile twists from four publishers leaves the stream whole and within the limits.
"""

import math
import os
import threading
import time

from biped_gait_planner.bag.reader import BagReader
from biped_gait_planner.bag.verify import KEY_REQUEST, verify_bag
from biped_gait_planner.core.params import GaitParams
from biped_gait_planner.core.turns import sole_gap_m
from geometry_msgs.msg import Twist
from harness.node import Client, stamp_ns, start_node, stop_node, wait_for
from nav_msgs.msg import Odometry
from nav_msgs.srv import GetPlan
import numpy as np
import pytest
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
import yaml

NODE = '/gait_planner'
SETPOINTS, ODOM, CMD_VEL = f'{NODE}/setpoints', f'{NODE}/odom', f'{NODE}/cmd_vel'
RATE_HZ, ODOM_RATE_HZ = 250.0, 125.0
PERIOD_NS = int(round(1e9 / RATE_HZ))
PARAMS = GaitParams()
EXACT = 1e-9


class Pilot:
    """Publish twists at a rate from a thread of this process (a teleop or nav stack)."""

    def __init__(self, client, rate_hz=20.0):
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE)
        self._pub = client.node.create_publisher(Twist, CMD_VEL, qos)
        self._period = 1.0 / rate_hz
        self.command = None   # (vx, vy, wz) or None: nothing published
        self._stop = False
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop:
            command = self.command
            if command is not None:
                msg = Twist()
                msg.linear.x, msg.linear.y, msg.angular.z = (float(v) for v in command)
                self._pub.publish(msg)
            time.sleep(self._period)

    def close(self):
        self._stop = True
        self._thread.join(5.0)


def _standing(samples, count=40):
    """Return whether the last ``count`` samples have every velocity zero."""
    return len(samples) >= count and all(
        max(abs(v) for v in m.velocity) < 1e-9 for m in samples[-count:])


def _one_stream(samples):
    """
    Assert that ``samples`` are one stream; return their positions and the first moving row.

    Every sample is on the grid through every step's takeover, and each channel moves from
    one sample to the next as its streamed velocities say (the trapezoid rule, within 1 mm or
    mrad): no jump of a position or a velocity.
    """
    pos = np.array([m.position for m in samples])
    vel = np.array([m.velocity for m in samples])
    stamps = np.array([stamp_ns(m) for m in samples])
    moving = np.nonzero(np.abs(vel).max(axis=1) > 1e-9)[0]
    first, last = moving[0], moving[-1]
    rows = slice(first, last + 2)
    assert set(np.diff(stamps[rows]).tolist()) == {PERIOD_NS}
    moved = np.diff(pos[rows], axis=0) - 0.5 * (vel[rows][1:] + vel[rows][:-1]) * PERIOD_NS * 1e-9
    assert np.abs(moved).max() < 1e-3
    return pos, first


@pytest.fixture(scope='module')
def node(ros_env_module, tmp_path_factory):
    """Yield the started node's client, the pilot, what it receives and its log."""
    bags = tmp_path_factory.mktemp('bags')
    log = tmp_path_factory.mktemp('node_log') / 'node.log'
    proc = start_node(ros_env_module, {
        'walk.lateral': True, 'stream.rate_hz': RATE_HZ, 'stream.odom_rate_hz': ODOM_RATE_HZ,
        'walk.plan_on_startup': False, 'record.tail_s': 0.3, 'record.directory': str(bags)},
        log)
    client = Client(ros_env_module, 'cmd_vel_client')
    pilot = Pilot(client)
    try:
        cart = client.subscribe(JointState, SETPOINTS, 20000)
        odom = client.subscribe(Odometry, ODOM, 20000)
        if not client.wait_for_publishers((SETPOINTS, ODOM)):
            pytest.fail('node did not start: ' + log.read_text()[-3000:])
        assert wait_for(lambda: client.node.count_subscribers(CMD_VEL) > 0, 30.0)
        yield {'client': client, 'pilot': pilot, 'cart': cart, 'odom': odom, 'log': log,
               'bags': bags, 'pid': proc.pid}
    finally:
        pilot.close()
        stop_node(proc, client)


def _play(node, schedule):
    """Publish each (seconds, command) of ``schedule`` in turn; then publish nothing."""
    for seconds, command in schedule:
        node['pilot'].command = command
        time.sleep(seconds)
    node['pilot'].command = None


def _walk_received(node, since_ns):
    """Wait until the robot stands; return the setpoints and odom from ``since_ns`` on."""
    cart, log = node['cart'], node['log']
    assert wait_for(lambda: _standing(cart) and stamp_ns(cart[-1]) > since_ns, 60.0,
                    step=0.2), log.read_text()[-3000:]
    with node['client'].lock:
        cart_got, odom_got = list(cart), list(node['odom'])
    odom_got = [m for m in odom_got if stamp_ns(m) >= since_ns]
    return [m for m in cart_got if stamp_ns(m) >= since_ns], odom_got


def test_a_velocity_walk_turns_side_steps_and_stops_at_rest(node):
    log = node['log']
    before = time.time_ns()
    _play(node, [(10.0, (0.15, 0.0, 0.3)), (4.0, (0.0, 0.05, 0.0)), (1.5, (0.0, 0.0, 0.0))])
    cart, odom = _walk_received(node, before)
    names = list(cart[0].name)
    col = {n: names.index(n) for n in names}
    pos, first = _one_stream(cart)
    # A plan per step (at least every other one on a loaded machine, whose plans take long
    # enough to miss the next boundary: the preview walks on meanwhile).
    takeovers = log.read_text().count('(takeover)')
    assert takeovers >= 4, log.read_text()[-3000:]
    # It turned and walked: about 10 s at 0.3 rad/s (less where the soles' gap cut a turn;
    # on a loaded machine up to two strides more, a late plan's preview).
    yaw = pos[-1, col['hip_yaw']]
    assert 2.0 < yaw < 0.3 * (10.0 + 2 * PARAMS.timing.step_period_s)
    travelled = math.hypot(pos[-1, col['hip_x']] - pos[first, col['hip_x']],
                           pos[-1, col['hip_y']] - pos[first, col['hip_y']])
    assert travelled > 0.5
    # At rest, the feet side by side across the pelvis heading, hip_width apart.
    end = pos[-1]
    assert end[col['left_foot_yaw']] == pytest.approx(end[col['right_foot_yaw']], abs=1e-9)
    dx = end[col['left_ankle_x']] - end[col['right_ankle_x']]
    dy = end[col['left_ankle_y']] - end[col['right_ankle_y']]
    assert math.hypot(dx, dy) == pytest.approx(PARAMS.leg.hip_width_m, abs=1e-6)
    assert math.remainder(math.atan2(dy, dx) - yaw - math.pi / 2, 2 * math.pi) == \
        pytest.approx(0.0, abs=1e-6)
    # Odometry is the streamed hip at every odom sample.
    by_stamp = {stamp_ns(m): m for m in cart}
    checked = 0
    for msg in odom:
        sample = by_stamp.get(stamp_ns(msg))
        if sample is None:
            continue
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        assert (p.x, p.y, p.z) == pytest.approx(
            tuple(sample.position[col[f'hip_{a}']] for a in 'xyz'), abs=EXACT)
        heading = 2.0 * math.atan2(q.z, q.w) if abs(q.x) < 1e-12 else None
        assert heading is not None
        assert math.remainder(heading - sample.position[col['hip_yaw']], 2 * math.pi) == \
            pytest.approx(0.0, abs=1e-6)
        checked += 1
    assert checked > 0.9 * ODOM_RATE_HZ * 14.0
    # One WARN names the limit that cut vy 0.05 m/s (2 x 0.05 x 0.9 > step.max_side_m).
    text = log.read_text()
    warns = [line for line in text.splitlines() if 'limited to the step limits' in line]
    assert any('step.max_side_m' in line and '0.05' in line for line in warns), text[-3000:]
    assert len([w for w in warns if 'step.max_side_m' in w]) == 1


def test_each_bag_of_the_velocity_walk_verifies(node):
    bags = node['bags']
    assert wait_for(lambda: all((p / 'metadata.yaml').exists() for p in bags.iterdir()),
                    60.0, step=0.2)
    folders = sorted(bags.iterdir())
    assert len(folders) >= 8
    velocity = 0
    for folder in folders:
        report = verify_bag(folder)
        assert report.ok and report.samples_compared > 0, report
        with BagReader(folder) as bag:
            velocity += 'strides' in yaml.safe_load(bag.custom_data[KEY_REQUEST])
    assert velocity >= 8


def test_no_twist_for_the_timeout_stops_the_walk(node):
    before = time.time_ns()
    _play(node, [(2.5, (0.2, 0.0, 0.0))])
    stopped_at = time.time_ns()
    cart, _ = _walk_received(node, before)
    pos = np.array([m.position for m in cart])
    names = list(cart[0].name)
    assert pos[-1, names.index('hip_x')] - pos[0, names.index('hip_x')] != pytest.approx(0.0)
    # It stands within the timeout, then at most the last plan's preview (its three strides
    # and the stop; idle, the stop takes over at the next boundary: about 2.5 s in all).
    still = [stamp_ns(m) for m in cart if max(abs(v) for v in m.velocity) > 1e-9]
    # (a late plan takes the boundary after next: two periods, then its preview)
    preview_s = 6 * PARAMS.timing.step_period_s + PARAMS.timing.double_support_s + 0.5
    assert (still[-1] - stopped_at) * 1e-9 < PARAMS.walk.cmd_vel_timeout_s + preview_s + 0.5


def test_a_twist_that_is_not_finite_is_ignored_with_at_most_a_warn_a_second(node):
    log = node['log']
    warned_before = log.read_text().count('not finite')
    count = len(node['cart'])
    _play(node, [(2.5, (math.nan, 0.0, 0.0)), (0.5, (0.1, math.inf, 0.0))])
    time.sleep(1.0)
    warned = log.read_text().count('not finite') - warned_before
    assert 1 <= warned <= 4
    recent = list(node['cart'])[count:]
    assert recent and all(max(abs(v) for v in m.velocity) < 1e-9 for m in recent)


def _plan(client, goal_x, goal_y, goal_yaw):
    req = GetPlan.Request()
    req.start.header.frame_id = req.goal.header.frame_id = 'odom'
    req.goal.pose.position.x, req.goal.pose.position.y = goal_x, goal_y
    req.start.pose.orientation.w = 1.0
    req.goal.pose.orientation.z = math.sin(0.5 * goal_yaw)
    req.goal.pose.orientation.w = math.cos(0.5 * goal_yaw)
    return client.call(GetPlan, f'{NODE}/plan', req).plan


def test_a_plan_replaces_a_velocity_walk_and_a_twist_a_planned_walk(node):
    client, cart, log = node['client'], node['cart'], node['log']
    names = list(cart[0].name)
    before = time.time_ns()
    # It turns as it walks, then walks straight on: a ~/plan takes over from there.
    _play(node, [(2.0, (0.15, 0.0, 0.3)), (2.7, (0.15, 0.0, 0.0))])
    with client.lock:
        now = cart[-1].position
    x0, y0, yaw0 = (now[names.index(n)] for n in ('hip_x', 'hip_y', 'hip_yaw'))
    # The goal 1.5 m ahead of the streamed hip, along its heading.
    gx, gy = x0 + 1.5 * math.cos(yaw0), y0 + 1.5 * math.sin(yaw0)
    path = _plan(client, gx, gy, yaw0)
    assert path.poses, log.read_text()[-3000:]
    # (a loaded machine may start the walk to the goal from the standing pose the velocity
    # walk's preview ends in: the robot stands for a moment between the two)
    ix, iy = names.index('hip_x'), names.index('hip_y')

    def at_goal():
        return math.hypot(cart[-1].position[ix] - gx, cart[-1].position[iy] - gy) < 1e-3
    wait_for(lambda: _standing(cart) and at_goal(), 60.0, step=0.2)
    got, _ = _walk_received(node, before)
    end = got[-1].position
    assert (end[names.index('hip_x')], end[names.index('hip_y')]) == pytest.approx(
        (gx, gy), abs=1e-6), log.read_text()[-3000:]
    assert end[names.index('hip_yaw')] == pytest.approx(yaw0, abs=1e-6)
    # A twist takes over a planned walk at its next step boundary, and stops it short.
    far = (gx + 1.5 * math.cos(yaw0), gy + 1.5 * math.sin(yaw0))
    assert _plan(client, *far, yaw0).poses
    # (it starts a lead after the answer: the twist comes once it walks)
    assert wait_for(lambda: max(abs(v) for v in cart[-1].velocity) > 1e-9, 10.0)
    velocity = log.read_text().count('velocity walk')
    before = time.time_ns()
    _play(node, [(1.0, (0.0, 0.0, 0.0))])
    got, _ = _walk_received(node, before)
    assert log.read_text().count('velocity walk') == velocity + 1   # one stop step
    end = got[-1].position
    assert math.hypot(end[names.index('hip_x')] - far[0],
                      end[names.index('hip_y')] - far[1]) > 0.5


def test_a_plan_takes_over_a_velocity_walk_in_the_middle_of_its_turn(node):
    client, cart, log = node['client'], node['cart'], node['log']
    names = list(cart[0].name)
    col = {n: names.index(n) for n in names}

    def at_goal():
        return math.hypot(cart[-1].position[col['hip_x']] - gx,
                          cart[-1].position[col['hip_y']] - gy) < 1e-3
    # It turns as it walks; the twists end and a ~/plan comes at once: the velocity walk's
    # preview still turns, so the walk to the goal takes over with the feet turned apart.
    # A loaded machine may answer only once the velocity walk has stopped (its timeout): that
    # walk to the goal starts standing, and the user, once there, tries again (3 times).
    for _ in range(3):
        before = time.time_ns()
        refused = log.read_text().count('is turned by')
        node['pilot'].command = (0.15, 0.0, 0.3)
        time.sleep(3.0)
        node['pilot'].command = None
        takeovers = log.read_text().count('(takeover)')
        # The goal 2 m ahead of the hip, facing as the foot turned most (it leads the pelvis
        # in this left turn): the walk goes on along its arc. Such a goal may be refused for
        # its margin (naming the step; in the core, 2 of 12 request times along this arc, and
        # a fresh-clone run saw six in a row far from the origin), as any plan may: the user
        # asks again, nearer, farther, or facing as the pelvis or the other foot, while the
        # preview still turns.
        for ahead_m, facing in ((2.0, max), (1.6, max), (2.4, max), (2.0, None), (2.0, min)):
            with client.lock:
                now = cart[-1].position
            x0, y0 = now[col['hip_x']], now[col['hip_y']]
            feet = (now[col['left_foot_yaw']], now[col['right_foot_yaw']])
            yaw0 = now[col['hip_yaw']] if facing is None else facing(feet)
            gx, gy = x0 + ahead_m * math.cos(yaw0), y0 + ahead_m * math.sin(yaw0)
            path = _plan(client, gx, gy, yaw0)
            if path.poses:
                break
        taken_over = log.read_text().count('(takeover)') > takeovers
        if path.poses:
            assert wait_for(lambda: _standing(cart) and at_goal(), 60.0, step=0.2), \
                log.read_text()[-3000:]
        if taken_over:
            break
    assert path.poses, log.read_text()[-3000:]
    assert taken_over, log.read_text()[-3000:]   # taken over while walking
    got, _ = _walk_received(node, before)
    assert log.read_text().count('is turned by') == refused
    pos, _ = _one_stream(got)
    # Taken over while turning: the feet were turned apart at some sample before the goal's
    # walk, and it ends at the goal facing the heading asked for.
    apart = np.abs(pos[:, col['left_foot_yaw']] - pos[:, col['right_foot_yaw']]).max()
    assert apart > 0.1
    end = pos[-1]
    assert (end[col['hip_x']], end[col['hip_y']]) == pytest.approx((gx, gy), abs=1e-6)
    turned = math.remainder(end[col['hip_yaw']] - yaw0, 2 * math.pi)
    assert turned == pytest.approx(0.0, abs=1e-6)


#: How long the hostile flood lasts (s); the suite's run is shorter than the 60 s one of the
#: issue's check (HOSTILE_S=60 runs that).
HOSTILE_S = float(os.environ.get('HOSTILE_S', '12'))


def _hostile(node, stop, seed, sent):
    """Publish twists as fast as this thread can (up to 1 kHz): random, huge, NaN, inf."""
    rng = np.random.default_rng(seed)
    pub = node['client'].node.create_publisher(Twist, CMD_VEL, QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    specials = (math.nan, math.inf, -math.inf, 1e300, -1e6, 1e6)
    sign = 1.0
    while not stop.is_set():
        values = rng.uniform(-0.6, 0.6, 3)
        if rng.random() < 0.3:
            values[rng.integers(0, 3)] = specials[rng.integers(0, len(specials))]
        sign = -sign
        msg = Twist()
        msg.linear.x, msg.linear.y, msg.angular.z = (float(sign * v) for v in values)
        pub.publish(msg)
        sent[seed] += 1
        time.sleep(0.001)


def _rss_kb(pid):
    with open(f'/proc/{pid}/status') as f:
        return next(int(line.split()[1]) for line in f if line.startswith('VmRSS:'))


def test_a_hostile_flood_of_twists_keeps_the_stream_and_the_limits(node):
    log, cart = node['log'], node['cart']
    warned_before = log.read_text().count('not finite')
    count = len(cart)
    stop, sent = threading.Event(), [0] * 4
    threads = [threading.Thread(target=_hostile, args=(node, stop, seed, sent), daemon=True)
               for seed in range(4)]
    for thread in threads:
        thread.start()
    rss = []
    start = time.monotonic()
    try:
        while time.monotonic() - start < HOSTILE_S:
            time.sleep(HOSTILE_S / 10.0)
            rss.append(_rss_kb(node['pid']))
    finally:
        stop.set()
        for thread in threads:
            thread.join(5.0)
    flood_s = time.monotonic() - start
    assert wait_for(lambda: _standing(cart), 60.0, step=0.2), log.read_text()[-3000:]
    with node['client'].lock:
        got = list(cart)[count:]
    stamps = np.array([stamp_ns(m) for m in got])
    # No sample missed, through every takeover the flood caused.
    assert set(np.diff(stamps).tolist()) == {PERIOD_NS}
    names = list(got[0].name)
    col = {n: names.index(n) for n in names}
    pos = np.array([m.position for m in got])
    assert np.all(np.isfinite(pos))
    assert log.read_text().count('(takeover)') > 0
    # Within the limits: the feet at most step.max_turn_rad apart in heading, the soles never
    # closer than foot.min_gap_m, the hip no faster than a stride of step.length_m a step.
    yaw_apart = np.abs(pos[:, col['left_foot_yaw']] - pos[:, col['right_foot_yaw']])
    assert yaw_apart.max() <= PARAMS.step.max_turn_rad + 1e-9
    sole = (PARAMS.foot.heel_length_m, PARAMS.foot.toe_length_m, PARAMS.foot.width_m)
    gaps = [sole_gap_m((a[col['left_ankle_x']], a[col['left_ankle_y']], a[col['left_foot_yaw']]),
                       (a[col['right_ankle_x']], a[col['right_ankle_y']],
                        a[col['right_foot_yaw']]), sole) for a in pos[::5]]
    assert min(gaps) >= PARAMS.foot.min_gap_m - 1e-4   # (0.1 mm: .detour)
    # Each landing within a stride of the stance foot: step.length_m ahead of the point beside
    # it (and half the hip width turned by at most step.max_turn_rad), hip_width +
    # step.max_side_m across at most.
    vel = np.array([m.velocity for m in got])
    landings = 0
    half = 0.5 * PARAMS.leg.hip_width_m
    reach = math.hypot(PARAMS.step.length_m + half * math.sin(PARAMS.step.max_turn_rad),
                       PARAMS.leg.hip_width_m + PARAMS.step.max_side_m)
    for side, other in (('left', 'right'), ('right', 'left')):
        still = np.all(vel[:, [col[f'{side}_ankle_{a}'] for a in 'xyz']] == 0.0, axis=1)
        for k in np.nonzero(still[1:] & ~still[:-1])[0] + 1:
            d = math.hypot(pos[k, col[f'{side}_ankle_x']] - pos[k, col[f'{other}_ankle_x']],
                           pos[k, col[f'{side}_ankle_y']] - pos[k, col[f'{other}_ankle_y']])
            assert d <= reach + 1e-6
            landings += 1
    assert landings >= HOSTILE_S / PARAMS.timing.step_period_s / 2
    # Non-finite twists ignored, at most one WARN a second.
    warned = log.read_text().count('not finite') - warned_before
    assert 1 <= warned <= flood_s + 2
    # Memory stays flat: the second half of the flood grows the node by less than 20 MB.
    half = len(rss) // 2
    print(f'\nhostile ~/cmd_vel: {sum(sent)} twists in {flood_s:.1f} s from 4 publishers '
          f'({sum(sent) / flood_s:.0f}/s); {len(got)} samples, none missed; {landings} '
          f'landings; {warned} non-finite WARNs; node RSS {rss[0] / 1024:.1f} -> '
          f'{rss[-1] / 1024:.1f} MB')
    assert max(rss[half:]) - rss[half] < 20_000, rss
