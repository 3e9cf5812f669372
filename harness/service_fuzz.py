"""
Seeded hostile ``~/plan`` (nav_msgs/GetPlan) and ``~/start`` (std_srvs/Trigger) requests.

Used by ``test/test_reliability_services.py`` and ``bench/bench_reliability.py``.
"""

import math
import random

from geometry_msgs.msg import PoseStamped
from nav_msgs.srv import GetPlan
from std_srvs.srv import Trigger

MAX_REQUEST_STEPS = 500  # the node's default walk.max_request_steps
STEP_M = 0.25
HIP_X = 6


def pose(x, frame='odom', y=0.0, z=0.0, w=1.0, qx=0.0):
    """Return a PoseStamped at ``x`` (and ``y``, ``z``, orientation ``qx``, ``w``)."""
    p = PoseStamped()
    p.header.frame_id = frame
    p.pose.position.x, p.pose.position.y, p.pose.position.z = x, y, z
    p.pose.orientation.x, p.pose.orientation.w = qx, w
    return p


def _request(rng, hip_x):
    """Return (kind, request, expect_plan) with hostile content; hip_x: a recent hip x."""
    r = rng.random()
    ahead = hip_x + 40.0  # beyond any takeover point of the walks planned here
    if r < 0.10:
        bad = rng.choice([math.nan, math.inf, -math.inf])
        field = rng.choice(['sx', 'gx', 'gy', 'gz', 'qx', 'w'])
        start, goal = pose(0.0), pose(ahead)
        target = {'sx': start.pose.position, 'gx': goal.pose.position,
                  'gy': goal.pose.position, 'gz': goal.pose.position,
                  'qx': goal.pose.orientation, 'w': goal.pose.orientation}[field]
        attr = {'sx': 'x', 'gx': 'x', 'gy': 'y', 'gz': 'z', 'qx': 'x', 'w': 'w'}[field]
        setattr(target, attr, bad)
        return 'non-finite', GetPlan.Request(start=start, goal=goal), False
    if r < 0.20:
        x = rng.choice([1e6, 1e300, -1e300, 2.6e3, 1.7e308])
        return 'huge', GetPlan.Request(start=pose(0.0), goal=pose(x)), False
    if r < 0.28:
        steps = MAX_REQUEST_STEPS + rng.randint(1, 50)
        return 'over the limit', GetPlan.Request(
            start=pose(0.0), goal=pose(hip_x + STEP_M * steps + 1.0)), False
    if r < 0.38:
        return 'behind', GetPlan.Request(start=pose(hip_x),
                                         goal=pose(hip_x - rng.uniform(1.0, 1e4))), False
    if r < 0.48:
        frame = rng.choice(['map', 'base_link', 'x' * 500, 'odom ', '\u00e9t\u00e9', '/odom'])
        which = rng.random() < 0.5
        return 'unknown frame', GetPlan.Request(
            start=pose(0.0, frame if which else 'odom'),
            goal=pose(ahead, 'odom' if which else frame)), False
    if r < 0.56:
        return 'trigger start', Trigger.Request(), None
    if r < 0.62:
        return 'empty request', GetPlan.Request(), True  # start == goal == 0: num_steps steps
    if r < 0.70:
        return 'start == goal', GetPlan.Request(start=pose(3.0, ''), goal=pose(3.0, '')), True
    if r < 0.74:
        return 'tolerance', GetPlan.Request(start=pose(0.0), goal=pose(ahead),
                                            tolerance=rng.choice([math.nan, -1.0, 1e30])), True
    if r < 0.78:
        # Near the limit: hundreds of steps, still within walk.max_request_steps.
        return 'long walk', GetPlan.Request(start=pose(0.0), goal=pose(
            hip_x + 40.0 + STEP_M * rng.randint(100, MAX_REQUEST_STEPS - 200))), True
    return 'walk', GetPlan.Request(start=pose(rng.uniform(-1e3, 1e3), ''),
                                   goal=pose(hip_x + rng.uniform(3.0, 8.0), '')), True


def request_worker(services, seed, count, results, stop, cart):
    """Send ``count`` seeded hostile requests; append (kind, planned, seconds, expect)."""
    rng = random.Random(seed)
    for _ in range(count):
        if stop.is_set():
            return
        hip_x = cart[-1].position[HIP_X]  # where the streamed walk is now
        kind, req, expect = _request(rng, hip_x)
        srv = (Trigger, 'start') if isinstance(req, Trigger.Request) else (GetPlan, 'plan')
        try:
            res, seconds = services.call(*srv, req, timeout=10.0)
        except TimeoutError as exc:
            results.append((kind, None, 10.0, str(exc)))
            stop.set()
            return
        if isinstance(res, GetPlan.Response):
            planned = len(res.plan.poses) > 0
        else:
            planned = res.success
        results.append((kind, planned, seconds, expect))
