"""
Ground under the walk: foothold heights and slopes, the ground profile, obstacle boxes (SPEC 7).

All x are measured from where the walk starts (``origin_x_m``).
"""

from dataclasses import dataclass

import numpy as np

from .errors import PlanningError
from .params import Terrain


@dataclass(frozen=True)
class Ground:
    """The terrain of one walk, resolved for its footholds."""

    terrain: Terrain
    origin_x_m: float
    step_length_m: float

    def foothold(self, index, x_m):
        """Return (height, slope) of foothold ``index`` (1-based landing) at ``x_m``."""
        kind = self.terrain.type
        if kind == 'rough':
            heights = self.terrain.foothold_heights_m
            slopes = self.terrain.foothold_slopes_rad
            for name, values in (('terrain.foothold_heights_m', heights),
                                 ('terrain.foothold_slopes_rad', slopes)):
                if values and index > len(values):
                    raise PlanningError(
                        f'step {index}: {name} has {len(values)} values, the walk needs one '
                        f'per foothold (at least {index})', name=name, step=index)
            h = heights[index - 1] if heights else 0.0
            q = slopes[index - 1] if slopes else 0.0
            return float(h), float(q)
        return float(self.height(np.array([x_m]))[0]), 0.0

    def boxes(self):
        """Return the obstacle boxes as rows (x_start, x_end, height) in walk coordinates."""
        if self.terrain.type != 'obstacles':
            return np.zeros((0, 3))
        raw = np.asarray(self.terrain.obstacles_m, dtype=float).reshape(-1, 3)
        x0 = raw[:, 0] + self.origin_x_m
        return np.column_stack([x0, x0 + raw[:, 1], raw[:, 2]])

    def height(self, x):
        """Return the ground height at ``x`` (boxes excluded; rough ground: see plan checks)."""
        x = np.asarray(x, dtype=float)
        if self.terrain.type == 'stairs':
            rel = (x - self.origin_x_m) / self.step_length_m + 0.5
            risers = np.clip(np.floor(rel), 0, self.terrain.num_stairs)
            return risers * self.terrain.stair_height_m
        return np.zeros_like(x)
