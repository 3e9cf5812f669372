"""
The state of a running walk at a step boundary, where a new plan takes over (SPEC 11).

:class:`BoundaryState` is what :meth:`~.walk.WalkPlan.boundary_state` returns and
:func:`~.planner.plan_walk` starts from; it is written into the new walk's request (a YAML/JSON
mapping) so that a bag's walk can be planned again.
"""

from dataclasses import dataclass, replace
import math
from typing import Any, Dict, Iterable, List, Mapping, Tuple

import numpy as np
from scipy.interpolate import PPoly

from .foot import Pivot
from .step import Foothold


def _pp_to_mapping(pp: Any) -> Dict[str, Any]:
    return {'x': pp.x.tolist(), 'c': pp.c.tolist()}


def _foothold_floats(f: Foothold) -> List[float]:
    """Return x, height, slope[, y[, yaw]] (a yaw only with a y, and only when it has one)."""
    values = [f.x_m, f.height_m, f.slope_rad, f.y_m, f.yaw_rad]
    while values[-1] is None:
        values.pop()
    return [float(v) for v in values if v is not None]


def _pp_from_mapping(m: Mapping[str, Any]) -> Any:
    return PPoly(np.asarray(m['c'], dtype=float), np.asarray(m['x'], dtype=float),
                 extrapolate=False)


def _constant(duration_s: float, value: float) -> Any:
    """Return ``value`` on [0, duration] as a cubic PPoly."""
    c = np.zeros((4, 1))
    c[3, 0] = value
    return PPoly.construct_fast(c, np.array([0.0, duration_s]), extrapolate=False)


def _floats(values: Iterable[Any]) -> List[float]:
    """Return plain floats (yaml.safe_dump refuses numpy's)."""
    return [float(v) for v in values]


@dataclass(frozen=True)
class BoundaryState:
    """
    The state of a running walk at a step boundary, where a new plan may take over.

    The rear foot is flat and about to swing; the front foot is finishing its heel strike,
    whose remaining motion (``front_*`` on ``[0, front_tail_s]``) the new plan inherits, flat
    from ``front_flat_s`` (None: at its end) on.
    """

    time_s: float
    rear_foot: str
    rear: Foothold
    front: Foothold
    hip_x: Tuple[float, ...]
    hip_z: Tuple[float, ...]
    front_x: PPoly
    front_z: PPoly
    front_pitch: PPoly
    front_pivot: Pivot | None = None
    origin_x_m: float = 0.0
    front_index: int = 0
    hip_y: Tuple[float, ...] | None = None
    front_flat_s: float | None = None
    #: The running walk's frame (:mod:`.frame`): the state is in it; the new walk is too.
    heading_rad: float = 0.0
    #: Whether the front foot lands over its heel (False: flat, its whole sole down from the
    #: boundary on; :func:`~.step.rolls`).
    front_rolls: bool = True

    @property
    def front_tail_s(self) -> float:
        """Return how long the front foot's swing window lasts after the boundary."""
        return float(self.front_x.x[-1])

    @property
    def front_pivot_end_s(self) -> float:
        """Return when, after the boundary, the front foot is flat (its heel strike ends)."""
        return self.front_tail_s if self.front_flat_s is None else self.front_flat_s

    def feet_y(self, hip_width_m: float) -> Tuple[float, float]:
        """Return the rear and the front foot's y (a state without them: +-hip_width / 2)."""
        half = 0.5 * hip_width_m if self.rear_foot == 'left' else -0.5 * hip_width_m
        return (half if self.rear.y_m is None else self.rear.y_m,
                -half if self.front.y_m is None else self.front.y_m)

    def facing(self) -> 'BoundaryState':
        """
        Return this state in the frame its front foot faces.

        A velocity walk turns while it walks, in the frame it started in, and a walk to a
        goal turns in place at its end; a walk to a goal takes over facing +x in its own
        frame (:mod:`.frame`). When the front foot (the stance foot of the new walk's first
        swing) is turned and down flat (no pivot, its tail at rest), the same state is
        returned in the frame turned by its heading: the positions, the hip's x and y states
        and the front foot's tail turned back, the front foot facing +x and the rear foot
        keeping its own heading in that frame (the first swing turns it in the air),
        ``heading_rad`` gaining the heading (not wrapped: the streamed headings stay
        continuous). Otherwise (the front foot faces +x, or it still rolls onto its sole)
        the state itself: the walk to a goal refuses a front foot still turned.
        """
        turn = self.front.yaw_rad or 0.0
        # (a piece 1e-15 s long, where the boundary time and a knot round apart, is no motion)
        still = all(not np.any(pp.c[:-1][:, np.diff(pp.x) > 1e-9])
                    for pp in (self.front_x, self.front_z))
        if not turn or self.front_pivot is not None \
                or not still or self.hip_y is None or None in (self.rear.y_m, self.front.y_m):
            return self
        c, s = math.cos(turn), math.sin(turn)

        def back(f: Foothold) -> Foothold:
            x, y = c * f.x_m + s * float(f.y_m or 0.0), c * float(f.y_m or 0.0) - s * f.x_m
            return replace(f, x_m=x, y_m=y, yaw_rad=(f.yaw_rad or 0.0) - turn)

        hx, hy = self.hip_x, self.hip_y
        hip_x = tuple(c * a + s * b for a, b in zip(hx, hy))
        hip_y = tuple(c * b - s * a for a, b in zip(hx, hy))
        rear, front = back(self.rear), back(self.front)
        tail = self.front_tail_s
        return replace(self, rear=rear, front=front, hip_x=hip_x, hip_y=hip_y,
                       front_x=_constant(tail, front.x_m),
                       heading_rad=self.heading_rad + turn)

    def to_mapping(self) -> Dict[str, Any]:
        """Return a YAML/JSON-able mapping (see :meth:`from_mapping`)."""
        floats = _floats
        p = self.front_pivot
        return {
            'time_s': float(self.time_s), 'rear_foot': self.rear_foot,
            'rear': _foothold_floats(self.rear), 'front': _foothold_floats(self.front),
            'hip_x': floats(self.hip_x), 'hip_z': floats(self.hip_z),
            'front_x': _pp_to_mapping(self.front_x), 'front_z': _pp_to_mapping(self.front_z),
            'front_pitch': _pp_to_mapping(self.front_pitch),
            'front_pivot': None if p is None else floats(
                [p.center_x_m, p.center_z_m, p.ankle_ref_x_m, p.ankle_ref_z_m, p.pitch_ref_rad]),
            'origin_x_m': float(self.origin_x_m), 'front_index': int(self.front_index),
        } | ({} if self.hip_y is None else {'hip_y': floats(self.hip_y)}) | (
            {} if self.front_flat_s is None else {'front_flat_s': float(self.front_flat_s)}) | (
            {'heading_rad': float(self.heading_rad)} if self.heading_rad else {}) | (
            {} if self.front_rolls else {'front_rolls': False})

    @classmethod
    def from_mapping(cls, m: Mapping[str, Any]) -> 'BoundaryState':
        """Rebuild a state written by :meth:`to_mapping`."""
        return cls(time_s=float(m['time_s']), rear_foot=m['rear_foot'],
                   rear=Foothold(*map(float, m['rear'])), front=Foothold(*map(float, m['front'])),
                   hip_x=tuple(map(float, m['hip_x'])), hip_z=tuple(map(float, m['hip_z'])),
                   front_x=_pp_from_mapping(m['front_x']), front_z=_pp_from_mapping(m['front_z']),
                   front_pitch=_pp_from_mapping(m['front_pitch']),
                   front_pivot=None if m['front_pivot'] is None else Pivot(
                       *map(float, m['front_pivot'])),
                   origin_x_m=float(m['origin_x_m']), front_index=int(m['front_index']),
                   hip_y=None if m.get('hip_y') is None else tuple(map(float, m['hip_y'])),
                   front_flat_s=None if m.get('front_flat_s') is None else float(
                       m['front_flat_s']), heading_rad=float(m.get('heading_rad', 0.0)),
                   front_rolls=bool(m.get('front_rolls', True)))
