"""
Core benchmark: plan and sample walks at 1 kHz, against raw scipy evaluation of the splines.

Figures (``run()``): ``core_plan_sample_10_steps_ms`` (plan + sample a 10-step walk at 1 kHz,
joints and ZMP included), ``core_plan_10_steps_ms``, ``core_plan_1000_steps_ms``,
``core_1000_vs_10_steps_ratio`` (planning cost), ``core_sampling_vs_scipy_ratio`` (sampling the
nine Cartesian channels with position, velocity and acceleration, against evaluating the same
scipy PPolys one by one: the baseline measured in the same run),
``core_sampling_with_joints_vs_scipy_ratio`` (full samples: IK and ZMP as well).
Best of several repetitions; goals from issue 2 in ``goals``.

``core_plan_sample_10_steps_zmp_median_ms`` (issue 11): the same in the default
``hip.mode: zmp`` (the hip fitted to the ZMP reference, the feasibility check), median of 21
runs, against ``core_plan_sample_10_steps_offsets_median_ms``, the paper's offsets hip, in the
same run (``core_zmp_vs_offsets_ratio``).
"""

import time

from biped_gait_planner.core.params import GaitParams
from biped_gait_planner.core.planner import plan_walk


def _best(func, repeat):
    best = float('inf')
    for _ in range(repeat):
        t0 = time.perf_counter()
        func()
        best = min(best, time.perf_counter() - t0)
    return best


def _median(func, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        func()
        times.append(time.perf_counter() - t0)
    return sorted(times)[len(times) // 2]


def _raw_scipy(plan, t):
    """Evaluate each channel's own scipy PPoly (position, velocity, acceleration)."""
    channels = []
    for track in plan._tracks:
        channels += [track.x, track.z, track.pitch]
    channels += list(plan._hip)
    derivatives = [(pp, pp.derivative(1), pp.derivative(2)) for pp in channels]

    def evaluate():
        return [[d(t) for d in triple] for triple in derivatives]
    return evaluate


def run(repeat: int = 7) -> dict:
    """Run the core benchmark and return its figures."""
    p10 = GaitParams().with_overrides({'walk.num_steps': 10})
    p1000 = GaitParams().with_overrides({'walk.num_steps': 1000})
    plan10 = plan_walk(p10)
    grid10 = plan10.grid(1000.0)
    plan_sample_10 = _best(lambda: plan_walk(p10).sample(plan10.grid(1000.0)), repeat)
    plan_10 = _best(lambda: plan_walk(p10), repeat)
    plan_1000 = _best(lambda: plan_walk(p1000), 3)
    plan1000 = plan_walk(p1000)
    grid1000 = plan1000.grid(1000.0)
    cart = _best(lambda: plan1000.sample_cartesian(grid1000), 3)
    full = _best(lambda: plan1000.sample(grid1000), 3)
    raw = _best(_raw_scipy(plan1000, grid1000), 3)
    offsets = p10.with_overrides({'hip.mode': 'offsets', 'walk.allow_infeasible': True})
    zmp_median = _median(lambda: plan_walk(p10).sample(plan10.grid(1000.0)), 21)
    offsets_median = _median(lambda: plan_walk(offsets).sample(plan10.grid(1000.0)), 21)
    return {
        'core_plan_sample_10_steps_zmp_median_ms': 1e3 * zmp_median,
        'core_plan_sample_10_steps_offsets_median_ms': 1e3 * offsets_median,
        'core_zmp_vs_offsets_ratio': zmp_median / offsets_median,
        'core_plan_sample_10_steps_ms': 1e3 * plan_sample_10,
        'core_plan_10_steps_ms': 1e3 * plan_10,
        'core_plan_1000_steps_ms': 1e3 * plan_1000,
        'core_1000_vs_10_steps_ratio': plan_1000 / plan_10,
        'core_sample_1000_steps_1khz_ms': 1e3 * full,
        'core_sample_cartesian_1000_steps_1khz_ms': 1e3 * cart,
        'core_raw_scipy_1000_steps_1khz_ms': 1e3 * raw,
        'core_sampling_vs_scipy_ratio': cart / raw,
        'core_sampling_with_joints_vs_scipy_ratio': full / raw,
        'core_samples_10_steps': int(len(grid10)),
        'core_samples_1000_steps': int(len(grid1000)),
        'goals': {'core_plan_sample_10_steps_ms': '<= 20',
                  'core_plan_sample_10_steps_zmp_median_ms': '<= 20',
                  'core_sampling_vs_scipy_ratio':
                  '<= 1.5', 'core_1000_vs_10_steps_ratio': '<= 120'},
    }


if __name__ == '__main__':
    import json
    print(json.dumps(run(), indent=2))
