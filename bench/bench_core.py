"""
Core benchmark: plan and sample walks at 1 kHz, against scipy evaluating the same splines.

Every figure is the median of ``n`` runs (``<key>_n`` beside it), hot or cold apart:

- hot: the core's caches hold what earlier runs of the same parameters put there (a node that
  re-plans with unchanged parameters);
- cold (``*_cold_*``): every cache of ``biped_gait_planner.core`` is emptied before each run
  (each ``functools.lru_cache`` and the swing cache), as in the first plan of a fresh process
  (imports done) or after a parameter change; hot and cold runs alternate, so that both see
  the same load of a shared machine.

Figures: ``core_plan_sample_10_steps_ms`` (plan + sample the default 10-step walk, the 3D
one, at 1 kHz, joints and ZMP included: the goal), ``core_plan_10_steps_ms``, the same of the
sagittal walk (``walk.lateral: false``) as ``*_sagittal_*``; of the sagittal walk:
``core_plan_1000_steps_ms`` and ``core_1000_vs_10_steps_ratio`` (planning cost; a 3D plan of
1000 steps takes ~5 s), ``core_sampling_vs_scipy_ratio`` (sampling the
nine Cartesian channels of a 100-step walk at 1 kHz, position, velocity and acceleration,
against scipy evaluating the very merged PPoly the product evaluates and its two derivatives:
the baseline measured in the same run), ``core_sampling_with_joints_vs_scipy_ratio`` (full
samples: IK and ZMP as well),
``core_plan_sample_10_steps_offsets_ms`` (the paper's offsets hip, against ``hip.mode: zmp``
in the sagittal walk: ``core_zmp_vs_offsets_ratio``). Goals in ``goals``.
"""

import functools
import sys
import time

import biped_gait_planner.core as core_package
from biped_gait_planner.core import swings
from biped_gait_planner.core.params import GaitParams
from biped_gait_planner.core.planner import plan_walk

RUNS = 21
RUNS_1000_STEPS = 21


def _median_ms(func, runs, before=None):
    """Return (median ms, n) of ``func()`` over ``runs`` runs; ``before()`` runs untimed."""
    times = []
    for _ in range(runs):
        if before is not None:
            before()
        t0 = time.perf_counter()
        func()
        times.append(time.perf_counter() - t0)
    return 1e3 * sorted(times)[len(times) // 2], len(times)


def _paired_ms(func, runs):
    """
    Return ((hot median ms, n), (cold median ms, n)) of ``func()``, hot and cold in turn.

    Each cold run follows a hot one (caches emptied first, untimed) and fills the caches again
    for the next hot run: on a shared machine both see the same load.
    """
    hot, cold = [], []
    func()  # the caches hold this function's entries before the first hot run
    for _ in range(runs):
        for times, before in ((hot, None), (cold, clear_core_caches)):
            if before is not None:
                before()
            t0 = time.perf_counter()
            func()
            times.append(time.perf_counter() - t0)
    return tuple((1e3 * sorted(t)[len(t) // 2], len(t)) for t in (hot, cold))


def core_caches():
    """Return the ``cache_clear`` of every lru_cache in the loaded core modules."""
    clears = []
    prefix = core_package.__name__ + '.'
    for name, module in sorted(sys.modules.items()):
        if not name.startswith(prefix) or module is None:
            continue
        for value in vars(module).values():
            if isinstance(value, functools._lru_cache_wrapper) and value.__module__ == name:
                clears.append(value.cache_clear)
    return clears


def clear_core_caches():
    """Empty every cache of the core: its lru_caches and the swing cache."""
    for clear in core_caches():
        clear()
    with swings.SWINGS._lock:
        swings.SWINGS._items.clear()


def _scipy_same_ppoly(plan, t):
    """Evaluate the plan's own merged PPoly and its derivatives with scipy (no clamping)."""
    merged, d1, d2 = plan._merged, plan._d1, plan._d2

    def evaluate():
        return merged(t), d1(t), d2(t)
    return evaluate


def run(runs: int = RUNS, runs_1000: int = RUNS_1000_STEPS) -> dict:
    """Run the core benchmark and return its figures."""
    p10 = GaitParams().with_overrides({'walk.num_steps': 10})
    s10 = p10.with_overrides({'walk.lateral': False})
    p1000 = s10.with_overrides({'walk.num_steps': 1000})
    offsets = s10.with_overrides({'hip.mode': 'offsets', 'walk.allow_infeasible': True})
    grid10 = plan_walk(p10).grid(1000.0)
    grid10s = plan_walk(s10).grid(1000.0)
    out = {}

    def put(key, func, n, cold=True):
        if not cold:
            out[f'{key}_ms'], out[f'{key}_n'] = _median_ms(func, n)
            return
        hot, cold = _paired_ms(func, n)
        out[f'{key}_ms'], out[f'{key}_n'] = hot
        out[f'{key}_cold_ms'], out[f'{key}_cold_n'] = cold

    put('core_plan_sample_10_steps', lambda: plan_walk(p10).sample(grid10), runs)
    put('core_plan_10_steps', lambda: plan_walk(p10), runs)
    put('core_plan_sample_10_steps_sagittal', lambda: plan_walk(s10).sample(grid10s), runs)
    put('core_plan_10_steps_sagittal', lambda: plan_walk(s10), runs)
    put('core_plan_1000_steps', lambda: plan_walk(p1000), runs_1000, cold=False)
    put('core_plan_sample_10_steps_offsets', lambda: plan_walk(offsets).sample(grid10s), runs,
        cold=False)
    # The plan ~/cmd_vel makes at every step: three strides of an arc, from a boundary of one.
    arc = plan_walk(p10, strides=[(0.15, 0.0, 0.3)] * 4)
    boundary = arc.boundary_state(arc.boundary_times_s()[1])
    put('core_plan_velocity_step',
        lambda: plan_walk(p10, start=boundary, strides=[(0.15, 0.0, 0.3)] * 3), runs)
    plan100 = plan_walk(s10.with_overrides({'walk.num_steps': 100}))
    grid100 = plan100.grid(1000.0)
    put('core_sample_cartesian_100_steps_1khz', lambda: plan100.sample_cartesian(grid100),
        runs, cold=False)
    put('core_sample_100_steps_1khz', lambda: plan100.sample(grid100), runs, cold=False)
    put('core_scipy_same_ppoly_100_steps_1khz', _scipy_same_ppoly(plan100, grid100), runs,
        cold=False)
    out.update({
        'core_1000_vs_10_steps_ratio': out['core_plan_1000_steps_ms']
        / out['core_plan_10_steps_sagittal_ms'],
        'core_sampling_vs_scipy_ratio': out['core_sample_cartesian_100_steps_1khz_ms']
        / out['core_scipy_same_ppoly_100_steps_1khz_ms'],
        'core_sampling_with_joints_vs_scipy_ratio': out['core_sample_100_steps_1khz_ms']
        / out['core_scipy_same_ppoly_100_steps_1khz_ms'],
        'core_zmp_vs_offsets_ratio': out['core_plan_sample_10_steps_sagittal_ms']
        / out['core_plan_sample_10_steps_offsets_ms'],
        'core_samples_10_steps': int(len(grid10)),
        'core_samples_100_steps': int(len(grid100)),
        'core_caches_cleared': len(core_caches()) + 1,
        'goals': {'core_plan_sample_10_steps_ms': '<= 20',
                  'core_sampling_vs_scipy_ratio': '<= 1.5',
                  'core_1000_vs_10_steps_ratio': '<= 120'},
    })
    return out


if __name__ == '__main__':
    import json
    print(json.dumps(run(), indent=2))
