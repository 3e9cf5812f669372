"""
The phase times of one swing (Fig. 4, SPEC 3 and 16): the one home of the contact schedule.

Every module takes the phase times from :class:`StepTimes`; none rebuilds them from the
timing parameters.
"""

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class StepTimes:
    """
    The phase times of one swing from its start, made from the ``timing`` parameters.

    Swing ``s`` of a walk starts at ``s T_c`` and moves the foot on ``[0, end_s]``. The foot
    is flat until ``heel_off_s`` (``timing.contact_overlap_s``, 0 in the paper), rolls over
    its toe until ``double_support_end_s`` (T_d, toe-off), passes the apex at ``apex_s``
    (T_m), strikes with its heel at ``period_s`` (T_c, when the next swing starts), rolls
    over its heel until ``foot_flat_s`` (T_c + T_d - overlap) and rests flat until ``end_s``
    (T_c + T_d). So the rear heel lifts ``overlap`` after the front heel strikes, and the
    front foot is flat ``overlap`` before the rear toe leaves: with an overlap the support
    never pinches to one edge of one foot.
    """

    double_support_end_s: float
    apex_s: float
    period_s: float
    end_s: float
    heel_off_s: float = 0.0
    foot_flat_s: float | None = None

    def __post_init__(self):
        """Set the foot-flat time to ``end_s`` when it is not given (no overlap)."""
        if self.foot_flat_s is None:
            object.__setattr__(self, 'foot_flat_s', self.end_s)

    @classmethod
    def of(cls, timing) -> 'StepTimes':
        """
        Return the phase times of ``timing``.

        Parameters
        ----------
        timing : Timing
            The timing parameters (T_d, T_m, T_c, the contact overlap).

        Returns
        -------
        StepTimes
            Its phase times.

        """
        end = timing.step_period_s + timing.double_support_s
        overlap = timing.contact_overlap_s
        return cls(double_support_end_s=timing.double_support_s, apex_s=timing.apex_time_s,
                   period_s=timing.step_period_s, end_s=end, heel_off_s=overlap,
                   foot_flat_s=end - overlap if overlap else end)

    @property
    def knots_s(self) -> tuple:
        """Return the swing's knot times: heel-off, toe-off, apex, heel strike, foot flat."""
        return (self.heel_off_s, self.double_support_end_s, self.apex_s, self.period_s,
                self.foot_flat_s)

    @property
    def contact_changes_s(self) -> tuple:
        """Return the swing's contact changes, each once: start, heel-off, toe-off, ..., end."""
        inner = (self.double_support_end_s, self.period_s)
        if self.heel_off_s:
            return (0.0, self.heel_off_s) + inner + (self.foot_flat_s, self.end_s)
        return (0.0,) + inner + (self.end_s,)

    @property
    def single_support_middle_s(self) -> float:
        """Return the middle of the swing's single support, (T_d + T_c) / 2."""
        return 0.5 * self.end_s

    def start_s(self, swing: Any) -> Any:
        """Return the walk time swing ``swing`` (0-based; int or array) starts at: s T_c."""
        return swing * self.period_s

    def walk_duration_s(self, num_swings: int) -> float:
        """Return when the last of ``num_swings`` swings ends: (n - 1) T_c + T_c + T_d."""
        return self.start_s(num_swings - 1) + self.period_s + self.double_support_end_s
