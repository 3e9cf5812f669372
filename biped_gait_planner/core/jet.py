"""
Second-order jets: a quantity with its first and second time derivatives, by the chain rule.

A :class:`Jet` holds (value, rate, acceleration) arrays. Arithmetic and the functions below
propagate both derivatives exactly: for ``f(u)``, ``f' u'`` and ``f'' u'^2 + f' u''``; a
product ``(uv)'' = u'' v + 2 u' v' + u v''``. The 3D legs (:mod:`.legs3d`) and the rigid
bodies (:mod:`.body3d`) are written once on jets, so their velocities and accelerations are
those of the positions by construction.
"""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Jet:
    """A value with its first and second time derivatives (arrays of one shape)."""

    v: np.ndarray
    d: np.ndarray
    dd: np.ndarray

    @classmethod
    def of(cls, triple) -> 'Jet':
        """Return the jet of a (position, velocity, acceleration) triple."""
        v, d, dd = (np.asarray(a, dtype=float) for a in triple)
        return cls(v, d, dd)

    @classmethod
    def constant(cls, value, like) -> 'Jet':
        """Return a constant jet shaped as ``like``'s arrays."""
        v = np.full(np.shape(like.v), float(value))
        return cls(v, np.zeros_like(v), np.zeros_like(v))

    def triple(self) -> tuple:
        """Return (value, rate, acceleration)."""
        return self.v, self.d, self.dd

    def __add__(self, other):
        """Return the sum (a jet or a constant)."""
        if isinstance(other, Jet):
            return Jet(self.v + other.v, self.d + other.d, self.dd + other.dd)
        return Jet(self.v + other, self.d, self.dd)

    __radd__ = __add__

    def __neg__(self):
        """Return the negation."""
        return Jet(-self.v, -self.d, -self.dd)

    def __sub__(self, other):
        """Return the difference."""
        return self + (-other)

    def __rsub__(self, other):
        """Return ``other - self``."""
        return (-self) + other

    def __mul__(self, other):
        """Return the product (a jet or a constant)."""
        if isinstance(other, Jet):
            return Jet(self.v * other.v, self.d * other.v + self.v * other.d,
                       self.dd * other.v + 2.0 * self.d * other.d + self.v * other.dd)
        return Jet(self.v * other, self.d * other, self.dd * other)

    __rmul__ = __mul__

    def __truediv__(self, other):
        """Return the quotient."""
        if isinstance(other, Jet):
            return self * reciprocal(other)
        return self * (1.0 / other)


def _chain(u: Jet, f0, f1, f2) -> Jet:
    """Return ``f(u)`` from f, f' and f'' at ``u.v``."""
    return Jet(f0, f1 * u.d, f2 * u.d * u.d + f1 * u.dd)


def reciprocal(u: Jet) -> Jet:
    """Return ``1 / u``."""
    r = 1.0 / u.v
    return _chain(u, r, -r * r, 2.0 * r * r * r)


def sin(u: Jet) -> Jet:
    """Return ``sin u``."""
    s, c = np.sin(u.v), np.cos(u.v)
    return _chain(u, s, c, -s)


def cos(u: Jet) -> Jet:
    """Return ``cos u``."""
    s, c = np.sin(u.v), np.cos(u.v)
    return _chain(u, c, -s, -c)


def sqrt(u: Jet) -> Jet:
    """Return ``sqrt u``."""
    r = np.sqrt(u.v)
    return _chain(u, r, 0.5 / r, -0.25 / (r * r * r))


def arccos(u: Jet) -> Jet:
    """Return ``arccos u`` (NaN outside [-1, 1])."""
    with np.errstate(invalid='ignore', divide='ignore'):
        value = np.arccos(np.where(np.abs(u.v) <= 1.0, u.v, np.nan))
        s = np.sqrt(1.0 - u.v * u.v)
        return _chain(u, value, -1.0 / s, -u.v / (s * s * s))


def arcsin(u: Jet) -> Jet:
    """Return ``arcsin u`` (NaN outside [-1, 1])."""
    with np.errstate(invalid='ignore', divide='ignore'):
        value = np.arcsin(np.where(np.abs(u.v) <= 1.0, u.v, np.nan))
        s = np.sqrt(1.0 - u.v * u.v)
        return _chain(u, value, 1.0 / s, u.v / (s * s * s))


def arctan2(y: Jet, x: Jet) -> Jet:
    """Return ``atan2(y, x)``: its rate (x y' - y x') / (x^2 + y^2), and that one's."""
    n = x.v * y.d - y.v * x.d
    dn = x.v * y.dd - y.v * x.dd
    q = x.v * x.v + y.v * y.v
    dq = 2.0 * (x.v * x.d + y.v * y.d)
    with np.errstate(invalid='ignore', divide='ignore'):
        return Jet(np.arctan2(y.v, x.v), n / q, (dn * q - n * dq) / (q * q))
