"""
Second-order jets: a quantity with its first and second time derivatives.

A :class:`Jet` holds (value, rate, acceleration) arrays. The compiled loops (:mod:`.kernels`)
propagate both derivatives exactly by the chain rule: for ``f(u)``, ``f' u'`` and
``f'' u'^2 + f' u''``; a product ``(uv)'' = u'' v + 2 u' v' + u v''``. The 3D legs
(:mod:`.legs3d`) and the rigid bodies (:mod:`.body3d`) are written once on jets, so their
velocities and accelerations are those of the positions by construction.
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
