"""
The exact sample grid of a stream: sample ``k`` at ``k / rate`` seconds, in integer nanoseconds.

The rate is held as an exact fraction, so that every stamp is ``floor(k * 1e9 / rate)`` with no
floating-point drift over hours; the streamer stamps its samples on this grid and ``verify``
checks recorded stamps against it.
"""

from fractions import Fraction
import math

import numpy as np


def rate_fraction(rate_hz) -> Fraction:
    """Return ``rate_hz`` as an exact fraction (denominator at most 1000)."""
    return Fraction(rate_hz).limit_denominator(1000)


def grid_offset_ns(k: int, rate: Fraction) -> int:
    """Return the exact stamp offset of sample ``k`` at ``rate``: floor(k * 1e9 / rate)."""
    return (k * 1_000_000_000 * rate.denominator) // rate.numerator


def first_index_at_or_after(offset_ns: int, rate: Fraction) -> int:
    """Return the smallest k whose stamp offset is >= ``offset_ns``."""
    if offset_ns <= 0:
        return 0
    k = (offset_ns * rate.numerator) // (1_000_000_000 * rate.denominator)
    while grid_offset_ns(k, rate) < offset_ns:
        k += 1
    while k > 0 and grid_offset_ns(k - 1, rate) >= offset_ns:
        k -= 1
    return k


def last_index_at_or_before(offset_ns, rate: Fraction):
    """Return the largest k whose stamp offset is <= ``offset_ns`` (an int or an int64 array)."""
    k = (offset_ns * rate.numerator) // (1_000_000_000 * rate.denominator)
    # Grid offsets are floored: step k up while the next grid point is still <= offset_ns.
    for _ in range(2):
        k = np.where(grid_offset_ns(k + 1, rate) <= offset_ns, k + 1, k)
    return k


def odom_every(rate_hz: float, odom_rate_hz: float) -> int:
    """
    Return n: ``~/odom`` is every n-th sample of the setpoint stream (``stream.odom_rate_hz``).

    The odom grid is the stream's own: sample ``k`` of a walk is also an odom sample when
    ``k % n == 0``, so odom stamps are setpoint stamps. n is the whole number nearest
    ``stream.rate_hz / stream.odom_rate_hz`` (as the exact fractions of :func:`rate_fraction`,
    halves rounded up), at least 1: odom runs at ``stream.rate_hz / n``, exactly
    ``stream.odom_rate_hz`` when it divides the stream's rate (50 Hz: every 2nd sample at
    100 Hz, every 20th at 1 kHz; at 125 Hz every 3rd, 41.7 Hz; at 30 Hz every sample).
    """
    ratio = rate_fraction(rate_hz) / rate_fraction(odom_rate_hz)
    return max(1, math.floor(ratio + Fraction(1, 2)))
