"""
The exact sample grid of a stream: sample ``k`` at ``k / rate`` seconds, in integer nanoseconds.

The rate is held as an exact fraction, so that every stamp is ``floor(k * 1e9 / rate)`` with no
floating-point drift over hours; the streamer stamps its samples on this grid and ``verify``
checks recorded stamps against it.
"""

from fractions import Fraction

import numpy as np

from .errors import ParameterError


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
    ``k % n == 0``, so odom stamps are setpoint stamps and their step is exactly
    ``1 / stream.odom_rate_hz``. ``stream.rate_hz / stream.odom_rate_hz`` (as the exact
    fractions of :func:`rate_fraction`) must be a whole number n >= 1; ParameterError names
    ``stream.odom_rate_hz`` otherwise.
    """
    ratio = rate_fraction(rate_hz) / rate_fraction(odom_rate_hz)
    if ratio.denominator == 1 and ratio >= 1:
        return int(ratio)
    texts = (f'{rate_hz / n:g}' for n in range(1, 101))
    whole = [t for t in texts if rate_fraction(rate_hz) / rate_fraction(float(t)) % 1 == 0][:4]
    raise ParameterError('stream.odom_rate_hz', odom_rate_hz,
                         f'must be stream.rate_hz ({rate_hz:g} Hz) divided by a whole '
                         'number: odom is every n-th setpoint sample, n = stream.rate_hz / '
                         f"stream.odom_rate_hz (e.g. {', '.join(whole)})")
