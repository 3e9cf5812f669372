"""
Rough ground: the swinging sole checked against the ground, independently of the planner.

The planner checks its own swings (``core/swings.py``) and reports ``contact_report``; this
test does not use either. It samples rough-terrain walks (several seeds and heights) every
0.5 ms, computes the sole points of each foot from the sampled ankle x, z and foot pitch and
the foot's lengths (its own geometry, not ``core/foot.py``), and evaluates the ground from the
terrain parameters alone (SPEC 7: foothold ``k`` lies ``k`` steps of ``step.length_m`` from the
start, at ``terrain.foothold_heights_m[k - 1]`` with slope ``terrain.foothold_slopes_rad[k - 1]``
in the foot-pitch sense; the plane of a foothold reaches halfway to the next one, where the
ground steps to the next plane).

The rule over rough ground (SPEC 5, pivot contact; ``terrain.clearance_m`` is the clearance over
boxes and risers, SPEC 15): no sole point is ever below the ground, nor is the corner of a step
between two footholds above the sole; a standing foot rests flat on its foothold; at lift-off
the toe, at touch-down the heel stays on the ground where it pivots.
"""

from biped_gait_planner.core.params import GaitParams
from biped_gait_planner.core.planner import plan_walk
import numpy as np
import pytest

#: Below the ground by more than this counts as penetration (SPEC 5: none).
TOLERANCE_M = 1e-6
INTERVAL_S = 0.0005
NUM_STEPS = 5
#: (seed, largest foothold height in m, largest slope in rad) of the walks checked.
CASES = [(1, 0.01, 0.05), (2, 0.02, 0.05), (3, 0.03, 0.08), (4, 0.04, 0.08), (5, 0.04, 0.03),
         (6, 0.02, 0.1)]


class Ground:
    """The rough ground of a walk, from its terrain parameters only."""

    def __init__(self, params):
        t = params.terrain
        n = len(t.foothold_heights_m)
        self.x = params.step.length_m * np.arange(n + 1)  # foothold 0: where the walk starts
        self.h = np.concatenate([[0.0], t.foothold_heights_m])
        self.q = np.concatenate([[0.0], t.foothold_slopes_rad])
        self.edges = 0.5 * (self.x[1:] + self.x[:-1])

    def plane(self, k, x):
        """Height of foothold ``k``'s plane at ``x`` (slope in the foot-pitch sense)."""
        return self.h[k] - np.tan(self.q[k]) * (x - self.x[k])

    def height(self, x):
        """Ground height at ``x``: the plane of the foothold whose half-way reach holds x."""
        k = np.searchsorted(self.edges, x)
        return self.plane(k, x)

    def corner(self, i):
        """Return (x, z) of the step corner between foothold ``i`` and ``i + 1``."""
        xb = self.edges[i]
        return xb, max(self.plane(i, xb), self.plane(i + 1, xb))


def _rough_walk(seed, height_m, slope_rad):
    """Return a planned rough walk for ``seed`` (the first draw that plans), and its draws."""
    rng = np.random.default_rng(seed)
    for _ in range(20):
        heights = np.round(rng.uniform(-height_m, height_m, NUM_STEPS + 2), 4)
        slopes = np.round(rng.uniform(-slope_rad, slope_rad, NUM_STEPS + 2), 4)
        params = GaitParams().with_overrides({
            'terrain.type': 'rough', 'walk.num_steps': NUM_STEPS,
            'terrain.foothold_heights_m': heights.tolist(),
            'terrain.foothold_slopes_rad': slopes.tolist()})
        try:
            return plan_walk(params)
        except Exception:  # noqa: B902 - an unreachable draw: draw again
            continue
    raise AssertionError(f'no rough walk of seed {seed} plans')


def _sole(params, xa, za, pitch, along):
    """Sole points ``along`` (heel < 0 < toe) of feet at ankle (xa, za) with ``pitch``."""
    f = params.foot
    c, s = np.cos(pitch)[:, None], np.sin(pitch)[:, None]
    return (xa[:, None] + along[None, :] * c - f.ankle_height_m * s,
            za[:, None] - along[None, :] * s - f.ankle_height_m * c)


@pytest.mark.parametrize('seed, height_m, slope_rad', CASES)
def test_swinging_soles_stay_above_rough_ground(seed, height_m, slope_rad):
    plan = _rough_walk(seed, height_m, slope_rad)
    params, ground = plan.params, Ground(plan.params)
    assert np.ptp(ground.h) > height_m / 2  # rough indeed
    f, times = params.foot, plan.step_times
    along = np.linspace(-f.heel_length_m, f.toe_length_m, 17)
    t = np.arange(0.0, plan.duration_s, INTERVAL_S)
    pos = plan.positions(t)
    swings = list(zip(plan.swing_feet, plan.swing_start_s))
    assert len(swings) == NUM_STEPS + 1
    lowest = []  # per swing, the lowest sole point in the air (mm above the ground)
    for s, (foot, t0) in enumerate(swings):
        sel = (t >= t0) & (t <= t0 + times.end_s)
        tt = t[sel] - t0
        xa, za, pitch = (pos[sel, 3 * foot + i] for i in range(3))
        sx, sz = _sole(params, xa, za, pitch, along)
        gap = sz - ground.height(sx)
        i = np.unravel_index(np.argmin(gap), gap.shape)
        assert gap[i] >= -TOLERANCE_M, (
            f'seed {seed}, swing {s + 1}: the sole point {along[i[1]]:+.3f} m from the ankle is '
            f'{-1e3 * gap[i]:.3f} mm below the ground at x = {sx[i]:.4f} m, '
            f't = {t0 + tt[i[0]]:.4f} s')
        # Step corners between footholds: above the sole (the straight line heel-toe), or
        # above the heel's or toe's path where it crosses the corner between two samples.
        for e in range(len(ground.edges)):
            xb, zb = ground.corner(e)
            for col in (0, -1):
                x, z = sx[:, col], sz[:, col]
                k = np.flatnonzero((x[:-1] - xb) * (x[1:] - xb) < 0.0)
                z_at = z[k] + (xb - x[k]) / (x[k + 1] - x[k]) * (z[k + 1] - z[k])
                assert np.all(z_at >= zb - TOLERANCE_M), (
                    f'seed {seed}, swing {s + 1}: the {("heel", "toe")[col]} passes the ground '
                    f'step at x = {xb:.4f} m {1e3 * (zb - z_at.min()):.3f} mm below its corner '
                    f'(z = {zb:.4f} m)')
            over = (sx[:, 0] <= xb) & (xb <= sx[:, -1])
            if over.any():
                w = (xb - sx[over, 0]) / (sx[over, -1] - sx[over, 0])
                line = sz[over, 0] + w * (sz[over, -1] - sz[over, 0])
                assert line.min() >= zb - TOLERANCE_M, (
                    f'seed {seed}, swing {s + 1}: the corner of the ground step at x = '
                    f'{xb:.4f} m is {1e3 * (zb - line.min()):.3f} mm above the sole')
        # Lift-off: the toe pivots on the ground where the foot stood; touch-down: the heel.
        lift = tt <= times.double_support_end_s
        down = tt >= times.end_s - times.double_support_end_s
        for phase, col, name in ((lift, -1, 'toe'), (down, 0, 'heel')):
            off = np.abs(gap[phase, col]).max()
            assert off <= TOLERANCE_M, (seed, s + 1, name, off)
            assert np.ptp(sx[phase, col]) <= TOLERANCE_M, (seed, s + 1, name, 'slips')
        # In the air between the contacts the sole is off the ground.
        t_d = times.double_support_end_s
        air = (tt > t_d + 0.05) & (tt < times.end_s - t_d - 0.05)
        lowest.append(1e3 * gap[air].min())
        assert gap[air].min() > 0.0, (seed, s + 1, gap[air].min())
    # Standing at the end: both feet flat on their footholds (heel to toe on the plane).
    for foot in (0, 1):
        xa, za, pitch = (pos[-1:, 3 * foot + i] for i in range(3))
        sx, sz = _sole(params, xa, za, pitch, along)
        k = int(np.argmin(np.abs(ground.x - xa[0])))
        np.testing.assert_allclose(sz, ground.plane(k, sx), atol=TOLERANCE_M, rtol=0)
    print(f'\nseed {seed}: lowest sole point in the air per swing (mm above the ground) '
          f'{np.round(lowest, 2).tolist()}')
