#!/usr/bin/env python3
"""
Benchmark harness of ``make bench``: run every ``bench/bench_*.py`` and merge the figures.

Each module defines ``run() -> dict`` of flat keys with their units in the names
(``plan_10_steps_ms``); nested dicts are flattened with dots. The merged figures go to
``bench/results.json`` (``--out``) as ``results: {module: {key: value}}``, next to the
previous file's results as ``previous`` and a ``comparison`` of every number present in both
(``ratio`` = current / previous), and the JSON is printed. ``figures`` holds every
module's keys in one flat mapping (stable names such as ``core_plan_sample_10_steps_ms``).
DDS stays on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) on a random ROS_DOMAIN_ID.

Two entries of ``run()``'s dict are not figures: ``goals`` (``{key: '<= 20'}``) and
``headline`` (a list of keys). The file opens with ``headline`` (``{key: value}``, the same keys
first in ``figures``) and ``goals`` (``{key: {goal, value, met}}``, ``met`` None when the figure
is missing or not a number), so one run can be quoted as a whole.

Usage: ``bench/run.py [--only core,node] [--out bench/results.json]``. With ``--only`` the
modules not run keep their previous figures (named in ``carried_over``). The exit status is 1
when a module failed (its error is recorded), else 0.
"""

import argparse
import datetime
import importlib.util
import json
import math
import os
from pathlib import Path
import platform
import random
import subprocess
import sys
import tempfile
import time
import traceback

BENCH_DIR = Path(__file__).resolve().parent
ROOT = BENCH_DIR.parent


def flatten(values, prefix=''):
    """
    Flatten nested dicts into one level with dotted keys.

    Parameters
    ----------
    values : dict
        What a module's ``run()`` returned.
    prefix : str
        Prefix of the keys (used by the recursion).

    Returns
    -------
    dict
        ``{key: value}`` with JSON-able scalar values (non-finite floats become strings).

    """
    out = {}
    for key, value in values.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            out.update(flatten(value, name + '.'))
        elif isinstance(value, float) and not math.isfinite(value):
            out[name] = str(value)
        elif isinstance(value, (bool, int, float, str)) or value is None:
            out[name] = value
        elif hasattr(value, 'item'):  # numpy scalars
            out[name] = value.item()
        else:
            out[name] = json.loads(json.dumps(value, default=str))
    return out


def discover(only=None):
    """Return ``{name: path}`` of the bench modules (``bench_<name>.py``), sorted."""
    found = {p.stem[len('bench_'):]: p for p in sorted(BENCH_DIR.glob('bench_*.py'))}
    if only:
        missing = sorted(set(only) - set(found))
        if missing:
            raise SystemExit(f'--only: no bench module for {missing}; found {sorted(found)}')
        found = {k: v for k, v in found.items() if k in only}
    return found


GOAL_OPERATORS = {'<=': lambda a, b: a <= b, '>=': lambda a, b: a >= b,
                  '<': lambda a, b: a < b, '>': lambda a, b: a > b, '==': lambda a, b: a == b}


def goal_met(goal, value):
    """
    Return whether ``value`` meets ``goal`` (``'<= 20'``, ``'>= 0.999'``, ``'== 0'``).

    None when ``value`` is missing or not a number; ValueError for a goal of another form.
    """
    parts = str(goal).split()
    if len(parts) != 2 or parts[0] not in GOAL_OPERATORS:
        raise ValueError(f'goal {goal!r}: must be "<op> <number>" with op one of '
                         f'{sorted(GOAL_OPERATORS)}')
    bound = float(parts[1])
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(
            value):
        return None
    return bool(GOAL_OPERATORS[parts[0]](value, bound))


def split_specs(values):
    """Take ``goals`` and ``headline`` out of a module's ``run()`` dict; return them."""
    goals = values.pop('goals', None) or {}
    headline = values.pop('headline', None) or []
    if not isinstance(goals, dict) or not isinstance(headline, (list, tuple)):
        raise TypeError('run(): goals must be a dict {key: "<= 20"}, headline a list of keys')
    for goal in goals.values():
        goal_met(goal, 0.0)  # its form is checked now, not when the file is read
    return {'goals': dict(goals), 'headline': list(headline)}


def goals_block(specs, figures):
    """Return ``{key: {goal, value, met}}`` of every module's goals against ``figures``."""
    out = {}
    for module, spec in specs.items():
        for key, goal in spec.get('goals', {}).items():
            value = figures.get(key, figures.get(f'{module}.{key}'))
            out[key] = {'goal': goal, 'value': value, 'met': goal_met(goal, value)}
    return out


def run_module(name, path):
    """Import one bench module, call its ``run()``; return (figures, error or None, specs)."""
    start = time.perf_counter()
    specs = {'goals': {}, 'headline': []}
    try:
        spec = importlib.util.spec_from_file_location(f'bench_{name}', path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module
        spec.loader.exec_module(module)
        values = module.run()
        if not isinstance(values, dict):
            raise TypeError(f'bench_{name}.run() returned {type(values).__name__}, not dict')
        specs = split_specs(values)
        figures = flatten(values)
        error = None
    except Exception:  # noqa: B902 - one failing module must not lose the others' figures
        figures, error = {}, traceback.format_exc()
    figures['bench_wall_s'] = round(time.perf_counter() - start, 3)
    return figures, error, specs


def compare(current, previous):
    """Return ``{module: {key: {previous, current, ratio}}}`` for numbers present in both."""
    out = {}
    for module, figures in current.items():
        old = previous.get(module, {})
        rows = {}
        for key, value in figures.items():
            before = old.get(key)
            numbers = all(isinstance(x, (int, float)) and not isinstance(x, bool)
                          for x in (value, before))
            if numbers:
                ratio = value / before if before else None
                rows[key] = {'previous': before, 'current': value,
                             'ratio': None if ratio is None else round(ratio, 4)}
        if rows:
            out[module] = rows
    return out


def merged_figures(results):
    """Return every module's figures in one flat mapping (``module.key`` on a name clash)."""
    seen = {}
    for figures in results.values():
        for key in figures:
            seen[key] = seen.get(key, 0) + 1
    return {(key if seen[key] == 1 else f'{module}.{key}'): value
            for module, figures in results.items() for key, value in figures.items()}


def git_commit():
    """Return the commit of the work tree (with ``+dirty`` when modified), or None."""
    try:
        commit = subprocess.run(['git', '-C', str(ROOT), 'rev-parse', 'HEAD'],
                                capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(['git', '-C', str(ROOT), 'status', '--porcelain',
                                '--untracked-files=no'],
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None
    return commit + ('+dirty' if dirty else '')


def main(argv=None):
    """Run the benchmarks, write the results file and print it; return the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--only', help='comma-separated module names (bench_<name>.py)')
    parser.add_argument('--out', default=str(BENCH_DIR / 'results.json'),
                        help='results file (default: bench/results.json)')
    args = parser.parse_args(argv)
    # Before any bench module can start a node: DDS on this machine only.
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.pop('ROS_LOCALHOST_ONLY', None)
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 100)))
    os.environ.setdefault('ROS_LOG_DIR', tempfile.mkdtemp(prefix='biped_gait_bench_log_'))
    sys.path[:0] = [str(BENCH_DIR), str(ROOT)]
    modules = discover(args.only.split(',') if args.only else None)
    out_path = Path(args.out)
    previous_doc = {}
    if out_path.is_file():
        try:
            previous_doc = json.loads(out_path.read_text(encoding='utf-8'))
        except ValueError:
            previous_doc = {}
    results, errors, specs = {}, {}, {}
    for name, path in modules.items():
        print(f'[bench] {name} ({path.name}) ...', file=sys.stderr, flush=True)
        figures, error, specs[name] = run_module(name, path)
        results[name] = figures
        if error:
            errors[name] = error
            print(f'[bench] {name} FAILED:\n{error}', file=sys.stderr, flush=True)
    previous = {
        'timestamp': previous_doc.get('timestamp'),
        'git_commit': previous_doc.get('git_commit'),
        'results': previous_doc.get('results', {}),
    }
    # ``--only``: the other modules keep their last figures (listed in ``carried_over``).
    carried = {name: figures for name, figures in previous['results'].items()
               if name not in results}
    specs = {**{name: spec for name, spec in previous_doc.get('specs', {}).items()
                if name in carried}, **specs}
    figures = merged_figures({**carried, **results})
    headline = [key for name in sorted(specs) for key in specs[name]['headline']]
    figures = {**{key: figures[key] for key in headline if key in figures}, **figures}
    doc = {
        'headline': {key: figures.get(key) for key in headline},
        'goals': goals_block(specs, figures),
        'timestamp': datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds'),
        'git_commit': git_commit(),
        'host': {'python': platform.python_version(), 'machine': platform.machine(),
                 'cpu_count': os.cpu_count(), 'platform': platform.platform()},
        'env': {k: os.environ.get(k) for k in ('ROS_AUTOMATIC_DISCOVERY_RANGE',
                                               'ROS_DOMAIN_ID')},
        'modules': sorted(modules),
        'carried_over': sorted(carried),
        'figures': figures,
        'results': {**carried, **results},
        'specs': specs,
        'errors': errors,
        'previous': previous,
        'comparison': compare(results, previous['results']),
    }
    text = json.dumps(doc, indent=2, sort_keys=False)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_path.with_suffix('.json.tmp')
    tmp.write_text(text + '\n', encoding='utf-8')
    tmp.replace(out_path)
    print(text)
    if not modules:
        print('[bench] no bench/bench_*.py module found', file=sys.stderr)
    return 1 if errors else 0


if __name__ == '__main__':
    sys.exit(main())
