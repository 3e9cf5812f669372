"""
The levels of the node's /diagnostics status: what is wrong now, not since start.

Stream problems count over the recent window (``RECENT_WINDOW_S``); the walk streamed is
judged by its own figures: the exact ZMP's margin inside the support (``zmp.min_margin_m``,
the planner's rule) and the joints against the URDF's limits. No rclpy here: the node turns the
result into a DiagnosticStatus.
"""

import time

from ..core.walk import CARTESIAN_CHANNELS
from ..stream.goals import standing_pose

OK, WARN, ERROR = 0, 1, 2
HIP_X = CARTESIAN_CHANNELS.index('hip_x')
#: Seconds of the recent window the stream's levels are taken over.
RECENT_WINDOW_S = 10.0
#: WARN when the ZMP comes closer to the support's edge than zmp.min_margin_m plus this (m).
ZMP_WARN_BAND_M = 0.005
#: WARN when a joint comes this close to a URDF position limit (rad).
JOINT_CLEARANCE_WARN_RAD = 0.05
#: WARN when a joint turns faster than this share of its URDF velocity limit.
JOINT_SPEED_WARN_RATIO = 0.9


def values(streamer, session, recording, params, realtime_priority, counts) -> dict:
    """
    Return the node's state as a flat dict: the stream, the walk, recording, refusals.

    ``counts`` holds the node's refusal counters (``plan_refusals``, ``plan_busy_refusals``,
    ``last_refused_request``); ``params`` the node's current parameters.
    """
    active, next_k, _, running = streamer.position()
    rate = active.rate_hz if active is not None else params.stream.rate_hz
    stats = streamer.stats.snapshot(recent=int(round(rate * RECENT_WINDOW_S)))
    if not running or active is None:
        state = 'idle'
    elif next_k <= active.last_walk_index:
        state = 'walking'
    else:
        state = 'standing'
    out = {
        'state': state,
        'samples_published': stats['published'], 'late_samples': stats['late'],
        'max_lateness_ms': stats['max_late_ms'],
        'p50_lateness_ms': stats['p50_late_ms'], 'p99_lateness_ms': stats['p99_late_ms'],
        'recent_window_s': RECENT_WINDOW_S,
        'recent_p50_lateness_ms': stats['recent_p50_late_ms'],
        'recent_p99_lateness_ms': stats['recent_p99_late_ms'],
        'recent_max_lateness_ms': stats['recent_max_late_ms'],
        'takeovers': stats['switches'],
        'rate_hz': rate,
        'realtime_priority': realtime_priority,
        'realtime_status': streamer.rt_status,
        'realtime_policy_fifo': streamer.policy_is_fifo(),
        'recording': recording.status if params.record.enabled else 'off',
        'recording_dropped': recording.dropped(active),
        'recording_errors': recording.errors,
        'stream_errors': len(streamer.errors),
        **counts,
        'recent_late_samples': stats['recent_late'],
    }
    if active is not None:
        plan = active.plan
        out['walk'] = active.info.walk
        out['walk_time_s'] = min(active.time_s(next_k), plan.duration_s)
        out['num_steps'] = plan.num_steps
        leg = plan.params.leg
        out['ik_reach_ratio'] = plan.max_reach_m / (leg.thigh_length_m + leg.shank_length_m)
        stab = getattr(plan, 'stability', None)
        if stab is not None:
            out['stability_margin_m'] = stab.margin_m
            out['double_support_margin_m'] = stab.double_support_margin_m
        out.update(plan_values(plan))
    for key, value in session.continuity().items():
        out[f'continuity_{key}'] = value
    return out


def plan_values(plan) -> dict:
    """Return the diagnostics figures of a walk's feasibility (empty before its check)."""
    figures = getattr(plan, 'feasibility', None)
    if figures is None:
        return {}
    out = {'zmp_min_margin_m': figures.min_margin_m,
           'zmp_outside_support_m': figures.zmp_outside_m,
           'joint_limit_clearance_rad': figures.joint_clearance_rad,
           'joint_speed_limit_ratio': figures.joint_speed_ratio}
    outside_y = getattr(figures, 'zmp_outside_y_m', None)
    if outside_y is not None:  # a 3D walk (walk.lateral): the ZMP y against the soles' width
        out['zmp_outside_support_y_m'] = outside_y
    return out


def plan_problems(plan) -> list:
    """Return (level, text) for each figure of the walk streamed that is not OK."""
    figures = getattr(plan, 'feasibility', None)
    if figures is None:
        return []
    out = []
    gate = plan.params.zmp.min_margin_m
    margin_mm = figures.min_margin_m * 1e3
    if figures.min_margin_m < gate:
        out.append((ERROR, f'ZMP margin {margin_mm:.1f} mm, under zmp.min_margin_m '
                           f'{gate * 1e3:g} mm (walk.allow_infeasible): {figures.reason}'))
    elif figures.min_margin_m < gate + ZMP_WARN_BAND_M:
        out.append((WARN, f'ZMP margin {margin_mm:.1f} mm, near zmp.min_margin_m '
                          f'{gate * 1e3:g} mm'))
    if figures.joint_clearance_rad < 0.0 or figures.joint_speed_ratio > 1.0:
        out.append((ERROR, f'joint limits of the URDF broken: {figures.reason}'))
    elif figures.joint_clearance_rad < JOINT_CLEARANCE_WARN_RAD or \
            figures.joint_speed_ratio > JOINT_SPEED_WARN_RATIO:
        out.append((WARN, f'joints near their URDF limits (clearance '
                          f'{figures.joint_clearance_rad:.3f} rad, speed '
                          f'{figures.joint_speed_ratio:.0%} of the limit)'))
    return out


class Recent:
    """
    Whether a counter grew within the recent window, seen at each status (one thread).

    The node's counters (recording errors, dropped messages, refusals) count since start; a
    status shows them as problems only while they are recent.
    """

    def __init__(self):
        self._count = 0
        self._grew_at = None

    def grew(self, count: int, now_s: float) -> bool:
        """Return True when ``count`` grew within RECENT_WINDOW_S before ``now_s``."""
        if count > self._count:
            self._count, self._grew_at = count, now_s
        return self._grew_at is not None and now_s - self._grew_at < RECENT_WINDOW_S


def stream_problems(values: dict, realtime_refused: bool, recent: dict) -> list:
    """
    Return (level, text) for the stream's problems in the recent window.

    ``recent`` says which of ``recording`` and ``refusal`` happened within the window.
    """
    out = []
    if values['recent_late_samples']:
        out.append((WARN, f"{values['recent_late_samples']} samples published more than one "
                          f'period late in the last {RECENT_WINDOW_S:g} s'))
    if realtime_refused:
        out.append((WARN, 'realtime priority refused'))
    if recent['recording']:
        out.append((WARN, f"recording problems (dropped {values['recording_dropped']}, "
                          f"errors {values['recording_errors']}): {values['recording']}"))
    if values.get('ik_reach_ratio', 0.0) > 1.0:
        out.append((ERROR, 'legs cannot reach'))
    if recent['refusal']:
        out.append((WARN, values['last_refused_request']))
    return out


class Judge:
    """The status of each diagnostics tick: recent problems, and the end of each walk."""

    def __init__(self):
        self._recent = {'recording': Recent(), 'refusal': Recent()}
        self._done_walk = None

    def status(self, values: dict, active, realtime_refused: bool) -> tuple:
        """
        Return (level, message, walk done line or None) of the node's ``values``.

        ``active`` is the Segment streamed (or None); the done line is given once per walk,
        at the first tick that finds it standing.
        """
        now = time.monotonic()
        recent = {'recording': self._recent['recording'].grew(
                      values['recording_dropped'] + values['recording_errors'], now),
                  'refusal': self._recent['refusal'].grew(values['plan_refusals'], now)}
        problems = stream_problems(values, realtime_refused, recent)
        done = None
        if active is not None:
            problems += plan_problems(active.plan)
            if values['state'] == 'standing' and active.info.walk != self._done_walk:
                self._done_walk = active.info.walk
                y = standing_pose(active)[1]
                done = (f'walk {active.info.walk} done: standing at x = '
                        f'{active.final_row[0][HIP_X]:.3f} m'
                        + (f', y = {y:.3f} m' if abs(y) >= 5e-4 else ''))
        return (*summary(values['state'], problems), done)


def summary(state: str, problems: list) -> tuple:
    """Return (level, message) of the status: the worst level, the problems in order."""
    level = max((lvl for lvl, _ in problems), default=OK)
    return level, f'{state}; ' + ('; '.join(text for _, text in problems) if problems else 'ok')
