"""
The velocity walk of ``~/cmd_vel``: the latest twist, its timeout, one plan per step.

:class:`VelocityDriver` keeps the latest finite command. Its :meth:`~VelocityDriver.tick`
(the node's timer) plans, for each step the walk streams, the next one: a velocity walk of
PREVIEW_STEPS strides of the latest command that takes over at the next step boundary
(:meth:`~.session.WalkSession.plan` with ``strides``), so each step takes the command in
force when it is planned and the walk is as continuous as every takeover. The strides that
follow the first are a preview for the hip's ZMP fit; the plan after replaces them.

- A zero command plans one stride that brings the feet side by side: the walk stops at rest
  at the next step.
- No twist for ``walk.cmd_vel_timeout_s`` counts as a zero command, then the driver rests
  until the next twist.
- A ``~/plan`` (:meth:`~VelocityDriver.on_plan`) or ``~/stop`` ends the velocity walk; the
  next twist takes over again.
- A twist that is not finite is ignored (:meth:`~VelocityDriver.on_twist` returns False;
  the caller warns at most once a second).
- A limit that cuts a command is named in one WARN per command and set of limits.
"""

import math
import threading
import time

from .session import plan_error_text, PLAN_ERRORS

#: Strides of the latest command in each plan (the first is walked, the others preview).
PREVIEW_STEPS = 3
#: A zero command: the feet come side by side and the walk stops.
STOP = (0.0, 0.0, 0.0)
#: After a step that cannot be planned, the next try waits this long (s): a later boundary.
RETRY_S = 0.5
#: The same failure (e.g. the planar robot, which refuses every velocity walk) is warned at
#: most this often (s).
REPEAT_WARN_S = 5.0


class VelocityDriver:
    """
    Turn the latest ``~/cmd_vel`` twist into one velocity-walk plan per step.

    Parameters
    ----------
    session : WalkSession
        The node's walk session.
    params_of : callable
        Returns the node's current GaitParams.
    logger
        Has ``info`` and ``warning``.
    clock : callable
        Monotonic seconds (``time.monotonic``).

    """

    def __init__(self, session, params_of, logger, clock=time.monotonic):
        self._session = session
        self._params_of = params_of
        self._logger = logger
        self._clock = clock
        self._lock = threading.Lock()
        self._command = STOP
        self._received_s = -math.inf
        self._driving = False      # a twist came after the last ~/plan or ~/stop
        self._followed = None      # the segment whose next step is planned
        self._failed = None        # the segment whose next step could not be planned,
        self._retry_s = -math.inf  # tried again from then on (its next boundary)
        self._warned = None        # (command, limits) of the last limits WARN
        self._last_warning = ('', -math.inf)   # (text, time) of the last failure WARN
        self.ignored = 0           # non-finite twists ignored

    def on_twist(self, vx: float, vy: float, wz: float) -> bool:
        """Keep a twist as the latest command; False (ignored) when a value is not finite."""
        if not (math.isfinite(vx) and math.isfinite(vy) and math.isfinite(wz)):
            self.ignored += 1
            return False
        with self._lock:
            self._command = (float(vx), float(vy), float(wz))
            self._received_s = self._clock()
            self._driving = True
        return True

    def on_plan(self) -> None:
        """End the velocity walk: a ``~/plan`` or ``~/stop`` replaced it."""
        with self._lock:
            self._driving = False

    def _timed_out(self) -> bool:
        """Return whether no twist came for ``walk.cmd_vel_timeout_s`` (under the lock)."""
        return self._clock() - self._received_s > self._params_of().walk.cmd_vel_timeout_s

    def command(self) -> tuple:
        """Return the command in force now: the latest twist, or zero after the timeout."""
        with self._lock:
            return STOP if self._timed_out() else self._command

    def tick(self) -> None:
        """Run on the node's timer: plan the next step of the velocity walk, if it is due."""
        with self._lock:
            if not self._driving:
                return
        command = self.command()
        moving = any(command)
        base, _, pending, running = self._session.state()
        if pending is not None:
            return   # the next step is planned already
        if not running or base is None:
            if not moving:
                self._rest()
                return
        elif base is self._followed or (not moving and _stops(base.info.strides)):
            if not moving:
                self._rest()
            return
        params = self._params_of()
        with self._session.lock:
            with self._lock:
                if not self._driving:
                    return   # a ~/plan came meanwhile: it wins
            if self._clock() < self._retry_s and base is self._failed:
                return
            seg, errors = None, []
            for strides in _candidates(command):
                try:
                    seg = self._session.plan(None, None, params, strides=strides)
                    break
                except PLAN_ERRORS as exc:
                    errors.append(f'{_text(strides[0] if strides else STOP)}: '
                                  f'{plan_error_text(exc)}')
            if seg is None:   # the walk streamed goes on (its preview, then it stops)
                self._failed, self._retry_s = base, self._clock() + RETRY_S
                self._warn_once(f'~/cmd_vel {_text(command)}: the next step cannot be '
                                f'planned ({"; ".join(errors)}); the walk streamed goes on, '
                                'and the next boundary is tried')
                return
            self._followed = base if running else None
        if errors:
            self._logger.warning(f'~/cmd_vel {_text(command)}: planned the next step as '
                                 f'{_describe(seg)} ({"; ".join(errors)})')
        limited = tuple(seg.plan.limited)
        if limited and self._warned != (command, limited):
            self._warned = (command, limited)
            self._logger.warning(f'~/cmd_vel {_text(command)}: limited to the step limits '
                                 f'({", ".join(limited)})')

    def _warn_once(self, text: str) -> None:
        """Warn ``text``, but not again within REPEAT_WARN_S (a twist the node cannot walk)."""
        now = self._clock()
        if text != self._last_warning[0] or now - self._last_warning[1] >= REPEAT_WARN_S:
            self._last_warning = (text, now)
            self._logger.warning(text)

    def _rest(self) -> None:
        """After a timeout, wait for the next twist (the walk stops or stands)."""
        with self._lock:
            if self._timed_out():
                self._driving = False


def _candidates(command) -> list:
    """
    Return the velocity walks to try for ``command``, best first.

    Moving: PREVIEW_STEPS strides of it, then of half of it (a stride the legs or the margin
    cannot take at once), then a stop. A stop: the feet side by side at the next step, then
    with one more step in place (the hip has longer to come to rest over the feet).
    """
    if any(command):
        half = tuple(0.5 * v for v in command)
        return [[command] * PREVIEW_STEPS, [half] * PREVIEW_STEPS, [], [STOP, STOP]]
    return [[], [STOP, STOP]]


def _stops(strides) -> bool:
    """Return whether a walk's ``strides`` (None: a walk to a goal) only stop it."""
    return strides is not None and not any(any(c) for c in strides)


def _describe(seg) -> str:
    strides = seg.info.strides
    return 'a stop' if _stops(strides) else f'strides of {_text(strides[0])}'


def _text(command) -> str:
    return '(vx, vy, wz) = (' + ', '.join(f'{v:.4g}' for v in command) + ')'
