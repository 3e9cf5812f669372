"""
``biped_gait robustness``'s options and figure (the command is ``main.cmd_robustness``).

A progress line per cell goes to stderr as the cell finishes, the table to stdout; ``--out``
writes the JSON report, ``--figure`` a bar chart of the base error per cell (:func:`write_figure`).
Exit 0 when every cell passed, 1 otherwise (2, bad input, is main's).
"""

import argparse
import os

import numpy as np


def _jobs(text: str) -> int:
    """Return ``--jobs`` as an int >= 1 (argparse reports the error, naming the option)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'must be a whole number >= 1, not {text!r}') from None
    if value < 1:
        raise argparse.ArgumentTypeError(f'must be >= 1, not {value}')
    return value


def add_parser(sub, parents, func) -> None:
    """Add the ``robustness`` command, run by ``func``, to the subparsers ``sub``."""
    p = sub.add_parser('robustness', parents=parents,
                       help='play the walk over a grid of robots and pushes (exit 1: a cell '
                       'fell or left the plan)',
                       description='Simulate the walk in MuJoCo over a grid: servo kp x sole '
                       'torsion, the pelvis CoM, masses and ground friction changed, pushes on '
                       'the pelvis. A line per cell on stderr, the table on stdout.')
    p.add_argument('--out', default=None, metavar='F.json', help='write the report as JSON')
    p.add_argument('--figure', default=None, metavar='F.png',
                   help='draw the base error of every cell (fell cells marked)')
    p.add_argument('--quick', action='store_true',
                   help='only the kp x torsion corners and a forward push mid single support')
    p.add_argument('--jobs', type=_jobs, default=len(os.sched_getaffinity(0)), metavar='N',
                   help='worker processes (default: the cores of this machine)')
    p.set_defaults(func=func)


def write_figure(report, path: str) -> None:
    """Draw the base error of each cell as a bar (fell cells hatched, red) with its limit."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    results = report.results
    names = [r.cell.name for r in results]
    errors = np.array([1000.0 * r.base_error_m for r in results])
    shown = np.nan_to_num(errors, nan=0.0)
    fig, ax = plt.subplots(figsize=(9.0, 0.32 * len(results) + 1.6))
    y = np.arange(len(results))[::-1]
    colours = ['tab:red' if r.fell else 'tab:green' if r.passed else 'tab:orange'
               for r in results]
    bars = ax.barh(y, shown, color=colours)
    for bar, r, value, row in zip(bars, results, errors, y):
        if r.fell:
            bar.set_hatch('//')
        text = f'fell at {r.fall_time_s:.2f} s' if r.fell else f'{value:.1f} mm'
        limit = 1000.0 * r.cell.base_error_limit_m
        ax.text(max(bar.get_width(), limit) + 1.0, row, text, va='center', fontsize=7)
        ax.plot([limit, limit], [row - 0.4, row + 0.4], color='black', lw=1.0)
    ax.set_yticks(y, names, fontsize=7)
    ax.set_xlabel('base error: max |pelvis - plan| (mm); black ticks: the limit of a pass')
    kind = '3D' if report.lateral else 'sagittal'
    ax.set_title(f'Robustness of the {kind} walk ({report.walk_duration_s:.2f} s): green walked, '
                 'orange off the plan, red hatched fell', fontsize=9)
    ax.set_xlim(0.0, max(60.0, float(np.nanmax(shown)) * 1.25 if len(shown) else 60.0))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
