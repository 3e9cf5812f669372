"""
Swings that go around the stance foot: no two soles come closer than ``foot.min_gap_m``.

A swing moves its ankle's x along the sagittal swing and its y and heading in the air
(:mod:`.lateral`). Walking straight, the swing sole passes the stance sole ``hip_width -
width`` apart; a stride that turns as it steps (:mod:`.strides`) passes it closer, its heel
or toe sweeping in. :func:`around_stance` finds each swing whose outline (seen from above)
comes closer to the stance sole than ``foot.min_gap_m`` between toe-off and heel strike, and
adds to its ankle a detour: a C2 shape (:func:`bump`), zero with zero velocity and
acceleration at toe-off and at heel strike, outwards along the stance foot's lateral axis,
just large enough. A swing that keeps the gap is left as it is (bit for bit).
"""

import math
from typing import Any, List, Sequence, Tuple

import numpy as np
from scipy.interpolate import PPoly

from . import interpolation as ip
from .params import GaitParams
from .phases import StepTimes
from .step import Foothold, in_plane
from .turns import Pose, sole_gaps_m

#: Samples of each swing's air phase the gap is checked at.
SAMPLES = 61
#: The detour aims this far beyond the gap (m), for the samples between those checked.
SLACK_M = 5e-4
#: Rounds of growing the detour until every sample keeps the gap.
ROUNDS = 8
#: The detour rises (and falls) over this share of the air phase.
RISE = 0.25


def bump(t0: float, t1: float, duration_s: float) -> PPoly:
    """
    Return the C2 detour shape on [0, duration]: 0 outside [t0, t1], 1 on most of it.

    It rises from rest over the first RISE of [t0, t1], holds, and falls to rest over the
    last RISE (a swing comes closest soon after toe-off or just before heel strike).
    """
    r = RISE * (t1 - t0)
    return ip.concatenate([ip.constant(0.0, t0, 0.0),
                           ip.join(t0, (0.0, 0.0, 0.0), t0 + r, (1.0, 0.0, 0.0), 3),
                           ip.constant(t0 + r, t1 - r, 1.0),
                           ip.join(t1 - r, (1.0, 0.0, 0.0), t1, (0.0, 0.0, 0.0), 3),
                           ip.constant(t1, duration_s, 0.0)])


def _added(pp: PPoly, other: PPoly, scale: float) -> PPoly:
    both = ip.merge([pp, other])
    return PPoly.construct_fast(both.c[..., 0] + scale * both.c[..., 1], both.x,
                                extrapolate=False)


def _pose(f: Foothold) -> Pose:
    return (f.x_m, float(f.y_m or 0.0), float(f.yaw_rad or 0.0))


def around_stance(params: GaitParams, tracks: Sequence[Any], lateral: Any,
                  footholds: Sequence[Foothold], swing_feet: Sequence[int],
                  lead_s: float) -> Tuple[List[Any], Any]:
    """
    Return the feet tracks and lateral tracks with a detour on each swing that needs one.

    ``tracks`` are the feet's :class:`~.walk.FootTrack` (x), ``lateral`` the
    :class:`~.lateral.LateralTracks` (y, yaw); swing s starts ``lead_s`` after its schedule
    time and stands on ``footholds[s + 1]``.
    """
    foot = params.foot
    sole = (foot.heel_length_m, foot.toe_length_m, foot.width_m)
    times = StepTimes.of(params.timing)
    lift, strike = times.knots_s[1], times.knots_s[3]
    tracks = list(tracks)
    feet_y = list(lateral.feet_y)
    duration = float(feet_y[0].x[-1])
    for s, f in enumerate(swing_feet):
        if not any(in_plane(h) for h in footholds[s:s + 3]):
            continue   # parallel feet along x pass hip_width - width apart
        t0 = times.start_s(s) + lead_s + lift
        t1 = times.start_s(s) + lead_s + strike
        t = np.linspace(t0, t1, SAMPLES)
        x, y, yaw = tracks[f].x(t), feet_y[f](t), lateral.feet_yaw[f](t)
        stance = _pose(footholds[s + 1])
        gaps = sole_gaps_m(np.column_stack([x, y, yaw]), stance, sole)
        if gaps.min() >= foot.min_gap_m - 1e-9:
            continue
        side = 1.0 if f == 0 else -1.0   # the left foot passes on the stance foot's left
        nx, ny = -side * math.sin(stance[2]), side * math.cos(stance[2])
        shape = bump(t0, t1, duration)
        phi = shape(t)
        amount = 0.0
        for _ in range(ROUNDS):
            short = np.where((gaps < foot.min_gap_m - 1e-9) & (phi > 0.1),
                             foot.min_gap_m + SLACK_M - gaps, 0.0)
            need = short / np.maximum(phi, 0.1)
            if not need.max() > 0.0:
                break
            amount += float(need.max())
            gaps = sole_gaps_m(np.column_stack([x + amount * nx * phi, y + amount * ny * phi,
                                                yaw]), stance, sole)
        track = tracks[f]
        tracks[f] = type(track)(x=_added(track.x, shape, amount * nx), z=track.z,
                                pitch=track.pitch, pivots=track.pivots)
        feet_y[f] = _added(feet_y[f], shape, amount * ny)
    return tracks, lateral.with_feet_y(tuple(feet_y))
