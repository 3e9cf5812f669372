"""
Seeded hostile ``~/plan`` (nav_msgs/GetPlan) and ``~/start`` (std_srvs/Trigger) requests.

Used by ``test/test_reliability_services.py`` and ``bench/bench_reliability.py``.
:func:`attribute` gives each refused valid request the reason the node logged for it and says
whether that reason is legitimate for that request (:func:`refusal_reason` names the reasons).
"""

import math
import random
import re
import time

from geometry_msgs.msg import PoseStamped
from nav_msgs.srv import GetPlan
from std_srvs.srv import Trigger

MAX_REQUEST_STEPS = 500  # the node's default walk.max_request_steps
STEP_M = 0.25
STEP_BACK_M = 0.10  # the node's default step.max_back_m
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
        # Farther behind than the steps back a request may take (walked backwards within).
        return 'behind', GetPlan.Request(start=pose(hip_x), goal=pose(
            hip_x - rng.uniform(STEP_BACK_M * MAX_REQUEST_STEPS + 10.0, 1e4))), False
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
    # The goals of the valid kinds below are jittered, so that the node's log line of a refusal
    # names one request (see attribute); the kinds above are refused whatever the jitter.
    if r < 0.74:
        return 'tolerance', GetPlan.Request(start=pose(0.0), goal=pose(
            hip_x + rng.uniform(3.0, 8.0)), tolerance=rng.choice([math.nan, -1.0, 1e30])), True
    if r < 0.78:
        # Hundreds of steps (160-260), within walk.max_request_steps.
        return 'long walk', GetPlan.Request(start=pose(0.0), goal=pose(
            hip_x + 40.0 + STEP_M * rng.randint(0, 100)
            + rng.uniform(0.0, 0.1))), True
    return 'walk', GetPlan.Request(start=pose(rng.uniform(-1e3, 1e3), ''),
                                   goal=pose(hip_x + rng.uniform(3.0, 8.0), '')), True


#: The kinds the node must plan (``expect`` True).
VALID_KINDS = ('walk', 'start == goal', 'empty request', 'tolerance', 'long walk')
#: The valid kind whose goal lies 40 m or more ahead (160-260 steps): over the node's 100
#: steps (LONG_WALK_STEPS of stream/session.py), planned only when little else is queued.
LONG_KINDS = ('long walk',)


def request_worker(services, seed, count, results, stop, cart):
    """
    Send ``count`` seeded hostile requests; append one tuple per answer.

    The tuple: (kind, planned, seconds, expect, sent, answered, text, message): ``sent`` and
    ``answered`` are ``time.monotonic()`` around the call, ``text`` the request as the node's
    log names it (GetPlan) or ``'~/start'``, ``message`` the Trigger answer's (else '').
    """
    from biped_gait_planner.ros.requests import request_text
    rng = random.Random(seed)
    for _ in range(count):
        if stop.is_set():
            return
        hip_x = cart[-1].position[HIP_X]  # where the streamed walk is now
        kind, req, expect = _request(rng, hip_x)
        trigger = isinstance(req, Trigger.Request)
        srv = (Trigger, 'start') if trigger else (GetPlan, 'plan')
        text = '~/start' if trigger else request_text(req)
        sent = time.monotonic()
        try:
            res, seconds = services.call(*srv, req, timeout=30.0)
        except TimeoutError as exc:
            results.append((kind, None, 30.0, str(exc), sent, time.monotonic(), text, ''))
            stop.set()
            return
        answered = time.monotonic()
        if isinstance(res, GetPlan.Response):
            planned, message = len(res.plan.poses) > 0, ''
        else:
            planned, message = res.success, res.message
        results.append((kind, planned, seconds, expect, sent, answered, text, message))


_REFUSAL = re.compile(r'~/plan \((.*)\) rejected: (.*)$')


def refusal_reason(text):
    """
    Return the reason of a refusal's text, as one short name.

    ``busy: plan in flight`` (another plan held the session for longer than the node waits),
    ``busy: backlog`` (earlier walks' plan topics and bags still being written), ``busy: long
    walk`` (a walk of hundreds of steps waits for an idle node), ``boundary passed`` (the
    takeover point passed while planning), ``crash`` (the planner failed), ``rule: <name>`` for
    a refusal that names a parameter or a step, else ``other``.
    """
    if text.startswith(('busy: another ~/plan is being computed',
                        'busy: a plan is being computed')):
        return 'busy: plan in flight'
    if text.startswith('busy: ') and 'plan announcements' in text:
        return 'busy: backlog'
    if text.startswith('busy: a walk of about'):
        return 'busy: long walk'
    if 'takeover boundary passed while planning' in text:
        return 'boundary passed'
    if 'the planner failed (' in text:
        return 'crash'
    named = re.match(r'([a-z_]+\.[a-z_.]+) = ', text)
    if named:
        return f'rule: {named.group(1)}'
    if re.match(r'step \d+: ', text):
        return 'rule: ' + re.sub(r'[-+0-9.]+', 'N', text.split(' at t = ')[0])[:60]
    return 'other'


def refusals_in(log_text):
    """Return the node log's ``~/plan`` refusals as (request text, reason text), in order."""
    out = []
    for line in log_text.splitlines():
        m = _REFUSAL.search(line)
        if m:
            out.append((m.group(1), m.group(2)))
    return out


def _holds_lock(result):
    """Return True if the request held the node's session (planned, or a ~/start done)."""
    kind, planned = result[0], result[1]
    if planned:
        return True
    return kind == 'trigger start' and 'busy' not in result[7]


def legitimate(result, reason, results, window_s=20.0, backlog=4):
    """
    Say whether ``reason`` is one that valid request ``result`` may be refused for.

    Busy because another plan was in flight: another request that held the session overlapped
    this one in time. Busy for the backlog: more than ``backlog`` other walks were planned in the
    ``window_s`` before the answer (their plan topics and bags are written after them). Busy as
    a long walk: one of LONG_KINDS, with another walk planned in that window or in flight. A
    passed takeover boundary: another request was in flight (the node was loaded). Nothing
    else (no rule, no crash) is legitimate for a valid request.
    """
    sent, answered = result[4], result[5]
    others = [o for o in results if o is not result]
    overlapping = [o for o in others if o[4] < answered and o[5] > sent]
    recent = [o for o in others if o[1] and answered - window_s <= o[5] <= answered]
    if reason == 'busy: plan in flight':
        return any(_holds_lock(o) for o in overlapping)
    if reason == 'busy: backlog':
        return len(recent) > backlog
    if reason == 'busy: long walk':
        return result[0] in LONG_KINDS and bool(recent or overlapping)
    if reason == 'boundary passed':
        return bool(overlapping)
    return False


def attribute(results, log_text, context=None):
    """
    Attribute every refused valid request to the reason the node logged for it.

    Returns (tally, unexplained): ``tally`` counts the valid requests by outcome (``planned``
    or their reason), ``unexplained`` lists (kind, text, reason or None, what was going on
    around it) of the refused valid
    requests whose reason is missing from the log or not legitimate for them
    (:func:`legitimate`). Requests of one text share its log lines in order; a text's
    legitimate reasons are matched as a multiset (identical requests, e.g. empty ones, cannot
    be told apart in the log). ``context``: every request sent around these (by default
    ``results``), for the legitimacy of a busy refusal.
    """
    context = results if context is None else context
    lines = {}
    for text, why in refusals_in(log_text):
        lines.setdefault(text, []).append(why)
    groups = {}
    for r in results:
        if r[3] is True:
            groups.setdefault(r[6], []).append(r)
    tally, unexplained = {}, []
    for text, group in groups.items():
        reasons = [refusal_reason(w) for w in lines.get(text, [])]
        refused = sorted((r for r in group if not r[1]), key=lambda r: r[5])
        tally['planned'] = tally.get('planned', 0) + len(group) - len(refused)
        if not refused:
            continue
        # All the lines of this text: an invalid request of the same text (a non-finite pose
        # prints as its finite part) is refused for its rule, never legitimate for a valid one,
        # and invalid requests are refused before the busy checks.
        pool = list(reasons)
        for r in refused:
            fit = next((w for w in pool if legitimate(r, w, context)), None)
            if fit is None:
                others = [o for o in context if o is not r]
                unexplained.append((r[0], text, pool[0] if pool else None, {
                    'planned in the 20 s before': sum(
                        1 for o in others if o[1] and r[5] - 20.0 <= o[5] <= r[5]),
                    'overlapping lock holders': sum(
                        1 for o in others if o[4] < r[5] and o[5] > r[4] and _holds_lock(o))}))
                if pool:
                    pool.pop(0)
                continue
            pool.remove(fit)
            tally[fit] = tally.get(fit, 0) + 1
    return tally, unexplained
