"""
A plan played over a grid of robots and disturbances in MuJoCo (``biped_gait robustness``).

The grid (SPEC 16), each cell one :class:`Cell` of :class:`~.settings.SimSettings`:

- ``servos``: servo kp {1000, 2000, 5000} N m/rad against sole torsion {0.02, 0.04} m;
- ``robot``: at the defaults (kp 2000, torsion 0.02), one change per cell: the pelvis centre
  of mass moved +-10 mm in x and in y, every body's mass and inertia x0.9 and x1.1, ground
  friction 0.6;
- ``push``: 10 N for 0.2 s on the pelvis, forward, backward, left and right, each at three
  phases of the walk's middle swing (:func:`push_times`).

The sagittal robot (``walk.lateral`` false) has no y: its grid leaves out the y offsets and the
sideways pushes. ``QUICK_CELLS`` names the subset of ``--quick``. A cell passes when the robot
walked (no fall) with a base error of at most BASE_ERROR_LIMIT_M (SOFT_BASE_ERROR_LIMIT_M at
kp below STIFF_KP_NM_PER_RAD). The cells run in worker processes (``spawn``: each builds its
MuJoCo model from the pickled plan); a cell's result depends on the cell alone, not on the
number of workers or the order they finish in.
"""

from concurrent.futures import as_completed, ProcessPoolExecutor
from dataclasses import dataclass
import math
import multiprocessing
from typing import Callable, Optional, Sequence

from .settings import Push, SimSettings

KPS_NM_PER_RAD = (1000.0, 2000.0, 5000.0)
TORSIONS_M = (0.02, 0.04)
COM_OFFSET_M = 0.010
MASS_SCALES = (0.9, 1.1)
LOW_FRICTION = 0.6
PUSH_FORCE_N = 10.0
PUSH_DURATION_S = 0.2
#: Push directions: name, unit force (x forward, y left).
DIRECTIONS = (('forward', 1.0, 0.0), ('backward', -1.0, 0.0), ('left', 0.0, 1.0),
              ('right', 0.0, -1.0))
#: Push phases of the middle swing: name and words.
PHASES = (('early_single', 'from toe-off (early single support)'),
          ('mid_single', 'centred on the middle of single support'),
          ('double', 'from heel strike (the double support and 50 ms after)'))
BASE_ERROR_LIMIT_M = 0.030
SOFT_BASE_ERROR_LIMIT_M = 0.050
STIFF_KP_NM_PER_RAD = 2000.0
#: ``--quick``: the kp x torsion corners and one push.
QUICK_CELLS = ('kp1000_torsion0.02', 'kp1000_torsion0.04', 'kp5000_torsion0.02',
               'kp5000_torsion0.04', 'push_forward_mid_single')


@dataclass(frozen=True)
class Cell:
    """One robot and disturbance of the grid: ``name`` (an id), ``group``, ``settings``."""

    name: str
    group: str
    description: str
    settings: SimSettings

    @property
    def base_error_limit_m(self) -> float:
        """Return the largest base error of a pass (softer servos are allowed more)."""
        stiff = self.settings.kp_nm_per_rad >= STIFF_KP_NM_PER_RAD
        return BASE_ERROR_LIMIT_M if stiff else SOFT_BASE_ERROR_LIMIT_M


@dataclass(frozen=True)
class CellResult:
    """
    What one cell's walk did.

    Attributes
    ----------
    cell : Cell
        The cell.
    fell : bool
        Whether it fell; ``fall_time_s`` (walk clock) and ``fall_reason`` say when and why.
    base_error_m : float
        Max pelvis position error against the plan over the walk: the largest of the
        report's x, (y,) z errors (NaN when it fell before the walk started).
    end_error_m : float
        The pelvis's distance from the planned pose at the last sample (the final pose; at the
        fall for a cell that fell).
    peak_torque_nm, peak_torque_joint : float, str
        The largest |servo torque| of any joint, and the joint.

    """

    cell: Cell
    fell: bool
    fall_time_s: Optional[float]
    fall_reason: Optional[str]
    base_error_m: float
    end_error_m: float
    peak_torque_nm: float
    peak_torque_joint: str

    @property
    def passed(self) -> bool:
        """Return whether the robot walked within the cell's base error limit."""
        return not self.fell and self.base_error_m <= self.cell.base_error_limit_m

    def verdict(self) -> str:
        """Return 'walked', 'walked, off the plan' or 'fell at t = ... s'."""
        if self.fell:
            return f'fell at t = {self.fall_time_s:.2f} s'
        return 'walked' if self.passed else 'walked, off the plan'

    def to_mapping(self) -> dict:
        """Return the result as a JSON-ready dict (NaN as None)."""
        def number(value):
            return value if value is not None and math.isfinite(value) else None

        return {'name': self.cell.name, 'group': self.cell.group,
                'description': self.cell.description,
                'settings': self.cell.settings.to_mapping(), 'passed': self.passed,
                'fell': self.fell, 'fall_time_s': number(self.fall_time_s),
                'fall_reason': self.fall_reason, 'base_error_m': number(self.base_error_m),
                'base_error_limit_m': self.cell.base_error_limit_m,
                'end_error_m': number(self.end_error_m),
                'peak_torque_nm': number(self.peak_torque_nm),
                'peak_torque_joint': self.peak_torque_joint}


def push_times(plan) -> dict:
    """
    Return the start (walk clock, s) of a push at each of PHASES, in the walk's middle swing.

    Swing ``s`` (``num_swings // 2``) starts at ``swing_start_s[s]``; the other foot stands
    alone from its toe-off (``double_support_end_s`` later) to its heel strike
    (``period_s``), then both stand until the next toe-off.
    """
    times = plan.step_times
    start = float(plan.swing_start_s[plan.num_swings // 2])
    toe_off, strike = start + times.double_support_end_s, start + times.period_s
    return {'early_single': toe_off,
            'mid_single': 0.5 * (toe_off + strike) - 0.5 * PUSH_DURATION_S,
            'double': strike}


def grid(plan, quick: bool = False) -> tuple:
    """Return the cells of the grid for ``plan`` (QUICK_CELLS when ``quick``), in order."""
    base = SimSettings()
    cells = [Cell(f'kp{kp:g}_torsion{torsion:g}', 'servos',
                  f'servo kp {kp:g} N m/rad, sole torsion {torsion:g} m',
                  base.but(kp_nm_per_rad=kp, torsion_m=torsion))
             for kp in KPS_NM_PER_RAD for torsion in TORSIONS_M]
    axes = 'xy' if plan.lateral is not None else 'x'
    for axis in axes:
        for sign in (1.0, -1.0):
            offset = (sign * COM_OFFSET_M, 0.0) if axis == 'x' else (0.0, sign * COM_OFFSET_M)
            mm = f'{sign * 1000.0 * COM_OFFSET_M:+g}mm'
            cells.append(Cell(f'com_{axis}{mm}', 'robot', f'pelvis CoM {mm} in {axis}',
                              base.but(pelvis_com_offset_m=offset)))
    for scale in MASS_SCALES:
        cells.append(Cell(f'mass_x{scale:g}', 'robot', f"every body's mass x{scale:g}",
                          base.but(mass_scale=scale)))
    cells.append(Cell(f'friction{LOW_FRICTION:g}', 'robot', f'ground friction {LOW_FRICTION:g}',
                      base.but(friction=LOW_FRICTION)))
    starts = push_times(plan)
    for direction, ux, uy in DIRECTIONS:
        if uy and plan.lateral is None:
            continue
        for phase, words in PHASES:
            push = Push(PUSH_FORCE_N * ux, PUSH_FORCE_N * uy, starts[phase], PUSH_DURATION_S)
            cells.append(Cell(f'push_{direction}_{phase}', 'push',
                              f'{PUSH_FORCE_N:g} N {direction} for {PUSH_DURATION_S:g} s at '
                              f't = {starts[phase]:.3f} s, {words}', base.but(push=push)))
    if quick:
        cells = [cell for cell in cells if cell.name in QUICK_CELLS]
    return tuple(cells)


def run_cell(plan, cell: Cell) -> CellResult:
    """Simulate ``plan`` with the cell's settings (3D or sagittal as the plan is)."""
    if plan.lateral is not None:
        from .simulate3d import simulate_3d as run
    else:
        from .simulate import simulate as run
    report = run(plan, cell.settings)
    axes = 'xyz' if plan.lateral is not None else 'xz'
    errors = [getattr(report, f'base_{axis}_error_m') for axis in axes]
    joint = max(report.peak_torque_nm, key=report.peak_torque_nm.get)
    return CellResult(cell=cell, fell=report.fell, fall_time_s=report.fall_time_s,
                      fall_reason=report.fall_reason,
                      base_error_m=max(errors) if all(map(math.isfinite, errors)) else math.nan,
                      end_error_m=report.end_base_error_m,
                      peak_torque_nm=report.peak_torque_nm[joint], peak_torque_joint=joint)


_WORKER_PLAN = None


def _start_worker(plan) -> None:
    """Keep the plan in a worker process (once, not with every cell)."""
    global _WORKER_PLAN
    _WORKER_PLAN = plan


def _run_in_worker(cell: Cell) -> CellResult:
    return run_cell(_WORKER_PLAN, cell)


def run_grid(plan, cells: Sequence[Cell], jobs: int = 1,
             progress: Optional[Callable[[int, CellResult], None]] = None) -> tuple:
    """
    Run ``cells`` on ``jobs`` processes; return their results in the order of ``cells``.

    ``progress(done, result)`` is called as each cell finishes (in the order they finish).
    With ``jobs`` 1 the cells run in this process.
    """
    results = {}

    def finished(result):
        results[result.cell.name] = result
        if progress is not None:
            progress(len(results), result)

    if jobs <= 1:
        for cell in cells:
            finished(run_cell(plan, cell))
    else:
        context = multiprocessing.get_context('spawn')
        with ProcessPoolExecutor(max_workers=min(jobs, len(cells)), mp_context=context,
                                 initializer=_start_worker, initargs=(plan,)) as pool:
            for future in as_completed([pool.submit(_run_in_worker, c) for c in cells]):
                finished(future.result())
    return tuple(results[cell.name] for cell in cells)


@dataclass(frozen=True)
class RobustnessReport:
    """The results of a grid: ``passed`` when every cell walked within its limit."""

    lateral: bool
    walk_duration_s: float
    num_steps: int
    quick: bool
    push_times_s: dict
    results: tuple

    @property
    def passed(self) -> bool:
        """Return whether every cell passed."""
        return all(result.passed for result in self.results)

    def to_mapping(self) -> dict:
        """Return the report as a JSON-ready dict."""
        return {'passed': self.passed, 'lateral': self.lateral,
                'walk_duration_s': self.walk_duration_s, 'num_steps': self.num_steps,
                'quick': self.quick, 'push_times_s': dict(self.push_times_s),
                'num_cells': len(self.results),
                'num_passed': sum(r.passed for r in self.results),
                'num_fell': sum(r.fell for r in self.results),
                'cells': [r.to_mapping() for r in self.results]}

    def table(self) -> str:
        """Return the results as a text table, one row per cell, and a last line of totals."""
        rows = [('cell', 'result', 'base error', 'limit', 'final', 'peak torque', 'why')]
        for r in self.results:
            rows.append((r.cell.name, r.verdict(), _mm(r.base_error_m),
                         _mm(r.cell.base_error_limit_m), _mm(r.end_error_m),
                         f'{r.peak_torque_nm:.1f} N m ({r.peak_torque_joint})',
                         r.fall_reason or ''))
        widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]) - 1)]
        lines = ['  '.join(cell.ljust(w) for cell, w in zip(row, widths)) + '  ' + row[-1]
                 for row in rows]
        mapping = self.to_mapping()
        lines.append(f"{mapping['num_passed']} of {mapping['num_cells']} cells passed, "
                     f"{mapping['num_fell']} fell")
        return '\n'.join(line.rstrip() for line in lines)


def robustness(plan, quick: bool = False, jobs: int = 1,
               progress: Optional[Callable[[int, CellResult], None]] = None
               ) -> RobustnessReport:
    """Play ``plan`` over the grid (see the module docstring) and return the report."""
    results = run_grid(plan, grid(plan, quick), jobs, progress)
    return RobustnessReport(lateral=plan.lateral is not None,
                            walk_duration_s=float(plan.duration_s), num_steps=plan.num_steps,
                            quick=quick, push_times_s=push_times(plan), results=results)


def _mm(value_m: float) -> str:
    """Return a length in mm, or '-' when there is none."""
    return f'{1000.0 * value_m:.1f} mm' if math.isfinite(value_m) else '-'
