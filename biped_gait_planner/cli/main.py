"""
The offline tool ``biped_gait`` (SPEC 10): plans, CSV files, figures, bags; no ROS needed.

Results and progress go to stdout, one line each (``simulate``'s progress goes to stderr, so
that its report stays alone on stdout); warnings and errors to stderr. Bad input is answered
with one line on stderr that names the parameter, its value and the rule, and exit status 2.
"""

import argparse
import json
import math
import sys
from typing import TextIO

import numpy as np
import yaml

from .robustness import add_parser as add_robustness_parser, write_figure
from ..core.errors import ParameterError, PlanningError
from ..core.params import load_params, NODE_NAME
from ..core.planner import optimize_offsets, plan_walk
from ..core.step import plan_step
from ..core.velocity import commands_at_steps

STEP_CHANNELS = ('ankle_x', 'ankle_z', 'ankle_pitch', 'hip_x', 'hip_z', 'hip_pitch')
MAX_RATE_HZ = 100000.0


class UsageError(Exception):
    """A command-line argument breaks a rule (reported like a ParameterError)."""


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line and exit status 2."""

    def error(self, message):
        raise UsageError(f'{self.prog}: {message}')


def _columns(channels):
    return [name + suffix for name in channels for suffix in ('', '_vel', '_acc')]


def _open_out(path: str, option: str = '--out') -> TextIO:
    """Open the file of ``option`` for writing, or raise the ParameterError that names it."""
    try:
        return open(path, 'w', encoding='utf-8')
    except OSError as exc:
        raise ParameterError(option, str(path), f'cannot be written ({exc.strerror})') from None


def _write_csv(path, header, table):
    with _open_out(path) as stream:
        np.savetxt(stream, table, delimiter=',', header=','.join(header), comments='',
                   fmt='%.10g')


def _grid(duration_s, rate_hz):
    if not (np.isfinite(rate_hz) and 0.0 < rate_hz <= MAX_RATE_HZ):
        raise ParameterError('--rate', rate_hz, f'must be > 0 and <= {MAX_RATE_HZ:g} Hz')
    n = int(np.floor(duration_s * rate_hz + 1e-9)) + 1
    return np.arange(n) / rate_hz


def _params(args):
    return load_params(args.params, args.p or ())


def _plan(args):
    """
    Plan the walk of ``args``: from ``--start`` to ``--goal`` (x m, y m, yaw rad).

    Without ``--goal``, ``walk.num_steps`` steps ahead (along the start's heading). The 3D
    robot walks from the start's heading and turns to the goal's at the goal; a y and a yaw
    other than 0 are refused when ``walk.lateral`` is false.
    """
    params = _params(args)
    for option, pose in (('--start', args.start), ('--goal', args.goal)):
        if pose is None:
            continue
        text = ' '.join(f'{v:g}' for v in pose)
        if not all(math.isfinite(v) for v in pose):
            raise ParameterError(option, text, 'must be three finite numbers: X Y YAW')
        if (pose[1] != 0.0 or pose[2] != 0.0) and not params.walk.lateral:
            raise ParameterError(option, text, 'Y and YAW must be 0 (walk.lateral is false: '
                                 'the planar robot walks along x only)')
    start = args.start or (0.0, 0.0, 0.0)
    goal = args.goal
    if getattr(args, 'cmd_vel', None) is not None:
        if goal is not None:
            raise ParameterError('--cmd-vel', args.cmd_vel, 'takes no --goal (a velocity walk '
                                 'goes where its commands take it)')
        return plan_walk(params, start_x_m=start[0], start_y_m=start[1], start_yaw_rad=start[2],
                         strides=commands_at_steps(_schedule(args.cmd_vel), params))
    return plan_walk(params, start_x_m=start[0], goal_x_m=None if goal is None else goal[0],
                     start_y_m=start[1], goal_y_m=None if goal is None else goal[1],
                     goal_yaw_rad=0.0 if goal is None else goal[2], start_yaw_rad=start[2])


def _schedule(text: str) -> list:
    """Return the commands of ``--cmd-vel "T VX VY WZ; ..."`` as (t, vx, vy, wz) tuples."""
    out = []
    for part in filter(None, (p.strip() for p in text.split(';'))):
        try:
            values = tuple(float(v) for v in part.split())
        except ValueError:
            values = ()
        if len(values) != 4:
            raise ParameterError('--cmd-vel', part, 'each command is "T VX VY WZ" (s, m/s, '
                                 'm/s, rad/s), commands separated by ";"')
        out.append(values)
    return out


def _mm(value_m):
    """Return a length in mm for the summaries (``nan`` when there is none)."""
    return f'{1000.0 * value_m:.1f} mm'


def _wrote(path, table, what):
    """Print the one-line summary of a CSV written: file, rows, what it holds."""
    print(f'wrote {path}: {len(table)} rows, {what}', flush=True)


def cmd_step(args):
    """Write the paper's single step as CSV."""
    plan = plan_step(_params(args))
    t = _grid(plan.duration_s, args.rate)
    values = plan.sample(t)                       # (n, 6, 3)
    table = np.column_stack([t, values.reshape(len(t), -1)])
    _write_csv(args.out, ['t'] + _columns(STEP_CHANNELS), table)
    _wrote(args.out, table, f"one step of {plan.duration_s:.3f} s (the paper's frame; "
           'no ZMP: see walk)')
    return 0


def walk_table(plan, t):
    """Return the columns and rows of the ``walk`` CSV at times ``t``."""
    s = plan.sample(t)
    parts = [t[:, None]]
    for pos, vel, acc in ((s.position, s.velocity, s.acceleration),
                          (s.joint_position, s.joint_velocity, s.joint_acceleration)):
        parts.append(np.stack([pos, vel, acc], axis=-1).reshape(len(t), -1))
    parts.append(s.zmp_x_m[:, None])
    header = ['t'] + _columns(plan.channels) + _columns(plan.joint_names) + ['zmp_x']
    if s.zmp_y_m is not None:  # a 3D walk (walk.lateral)
        parts.append(s.zmp_y_m[:, None])
        header.append('zmp_y')
    parts.append(s.joint_effort)   # the feedforward torques (N m), last
    header += [f'{name}_effort' for name in plan.joint_names]
    return header, np.hstack(parts)


def walk_summary(plan) -> str:
    """
    Return the walk's figures in words: steps, duration, ZMP margins, knots contact errors.

    The margins are the signed ZMP distances to the support ends (positive inside) in single
    and double support (``WalkPlan.stability``); with ``walk.contact: knots`` the sole's
    deepest sink below the ground and the largest toe or heel slip (``contact_report``).
    """
    st = plan.stability
    steps = f'{plan.num_steps} step' + ('' if plan.num_steps == 1 else 's')
    text = (f'{steps}, {plan.duration_s:.3f} s, ZMP margin (+ inside) '
            f'{_mm(st.margin_m)} single support, {_mm(st.double_support_margin_m)} double '
            f'support, {_mm(plan.min_margin_m)} smallest (x and y)')
    if plan.params.walk.contact == 'knots':
        report = plan.contact_report
        text += f', knots contact: sink {_mm(report["max_sink_m"])}, slip ' \
            f'{_mm(report["max_slip_m"])}'
    return text


def cmd_walk(args):
    """Write the whole walk as CSV."""
    plan = _plan(args)
    header, table = walk_table(plan, _grid(plan.duration_s, args.rate))
    _write_csv(args.out, header, table)
    _wrote(args.out, table, walk_summary(plan))
    if plan.infeasibility is not None:
        print(f'biped_gait: warning: planned although infeasible (walk.allow_infeasible): '
              f'{plan.infeasibility}', file=sys.stderr)
    return 0


def optimize_yaml(params, result) -> str:
    """
    Return the offsets of ``optimize_offsets`` as a params file for the node and ``--params``.

    ``hip.mode: offsets`` makes the walk use them, in the sagittal walk (``walk.lateral:
    false``: the 3D walk's hip follows the ZMP); the margins are comments. When even the
    best offsets leave the ZMP closer to the support's edge than ``zmp.min_margin_m``, the file
    also sets ``walk.allow_infeasible: true`` (and says so), or the walk would be refused.
    """
    values = {'hip.liftoff_offset_m': result.liftoff_offset_m,
              'hip.touchdown_offset_m': result.touchdown_offset_m, 'hip.mode': 'offsets',
              'walk.lateral': False}
    lines = [
        f'# biped_gait optimize: the hip offsets x_sd, x_ed of the best whole-walk ZMP margin '
        f'({params.zmp.model} model)',
        f'# margin_m: {result.margin_m:.6f}  (+ inside; the smaller of single and double '
        f'support)',
        f'# initial_margin_m: {result.initial_margin_m:.6f}  (with hip.liftoff_offset_m = '
        f'{params.hip.liftoff_offset_m:g}, hip.touchdown_offset_m = '
        f'{params.hip.touchdown_offset_m:g})']
    if result.margin_m < params.zmp.min_margin_m:
        values['walk.allow_infeasible'] = True
        lines.append(f"# the ZMP comes closer to the support's edge than zmp.min_margin_m = "
                     f'{params.zmp.min_margin_m:g}: walk.allow_infeasible plans it anyway')
    lines.append('# use: biped_gait walk --params F.yaml, or gait_planner --ros-args '
                 '--params-file F.yaml (merge it into your params file to keep the others)')
    document = yaml.safe_dump({NODE_NAME: {'ros__parameters': values}}, sort_keys=False)
    return '\n'.join(lines) + '\n' + document


def cmd_optimize(args):
    """Print the hip offsets that maximise the stability margin as a params YAML (or JSON)."""
    # The offsets are the paper's sagittal hip: the walk optimized is the sagittal one.
    params = load_params(args.params, ['walk.lateral:=false', *(args.p or ())])
    result = optimize_offsets(params)
    if not math.isfinite(result.margin_m):
        raise PlanningError('no hip offsets in (0, step.length_m / 2) give a walk that can be '
                            'planned', name='hip.liftoff_offset_m')
    if args.json:
        text = json.dumps({'liftoff_offset_m': result.liftoff_offset_m,
                           'touchdown_offset_m': result.touchdown_offset_m,
                           'margin_m': result.margin_m,
                           'initial_margin_m': result.initial_margin_m}) + '\n'
    else:
        text = optimize_yaml(params, result)
    if args.out:
        with _open_out(args.out) as stream:
            stream.write(text)
    print(text, end='')
    return 0


def cmd_figures(args):
    """Write the paper's figures, the walk plots and the animation."""
    from .figures import write_figures
    write_figures(_params(args), args.out, progress=lambda path: print(path, flush=True))
    return 0


def cmd_verify(args: argparse.Namespace) -> int:
    """
    Re-plan each bag's walk and compare every recorded sample; exit 1 if a bag fails.

    One PASS or FAIL line per bag on stdout, as soon as the bag is done (a bag that cannot be
    read is a FAIL line with the reason); ``--json FILE`` also writes the summary of
    ``VerifyReport.to_mapping``, ``--json -`` prints it instead of the lines.
    """
    from ..bag.verify_many import verify_bags
    to_stdout = args.json == '-'
    out = _open_out(args.json, '--json') if args.json and not to_stdout else None
    try:
        report = verify_bags(args.bags, progress=None if to_stdout else
                             lambda verdict: print(verdict.describe(), flush=True))
        if args.json:
            stream = sys.stdout if to_stdout else out
            json.dump(report.to_mapping(), stream, indent=2, allow_nan=False)
            stream.write('\n')
    finally:
        if out is not None:
            out.close()
    return 0 if report.ok else 1


def cmd_recover(args):
    """Salvage the messages of a bag whose writer was killed."""
    from ..bag.recover import recover_bag
    result = recover_bag(args.bag, args.out)
    print(result.describe())
    return 0


def cmd_replay(args):
    """Republish a bag with its recorded timing and QoS (needs rclpy)."""
    from ..ros.replay import replay_bag
    if not (np.isfinite(args.rate) and args.rate > 0.0):
        raise ParameterError('--rate', args.rate, 'must be > 0')
    result = replay_bag(args.bag, rate=args.rate, loop=args.loop)
    print(result.describe())
    return 0


def cmd_simulate(args):
    """Play the walk on the URDF in MuJoCo; exit 1 when the robot falls."""
    try:
        from ..sim.settings import Push, SimSettings
        from ..sim.simulate import simulate
    except ImportError as exc:
        raise UsageError(f'simulate needs the mujoco package ({exc})') from None
    given = {'kp_nm_per_rad': args.kp, 'kv_nm_s_per_rad': args.kv, 'torsion_m': args.torsion,
             'friction': args.friction, 'push': None if args.push is None else Push(*args.push),
             'feedforward': None if args.feedforward else False}
    settings = SimSettings(**{k: v for k, v in given.items() if v is not None})
    plan = _plan(args)
    out = _open_out(args.out) if args.out else None

    def progress(done_s, total_s):
        text = (f'simulating the walk in MuJoCo ({walk_summary(plan)}), {total_s:.1f} s with '
                f'settling and standing' if done_s == 0.0
                else f'simulated {done_s:.0f} of {total_s:.1f} s')
        print(f'biped_gait: {text}', file=sys.stderr, flush=True)

    if plan.lateral is not None:  # a 3D walk: the free-standing 3D robot
        from ..sim.simulate3d import simulate_3d
        run = simulate_3d
    else:
        run = simulate
    try:
        report = run(plan, settings, progress=progress)
        if out is not None:
            json.dump(report.to_mapping(), out, indent=2)
            out.write('\n')
    finally:
        if out is not None:
            out.close()
    print(report.describe())
    return 1 if report.fell else 0


def cmd_robustness(args: argparse.Namespace) -> int:
    """Run the grid; print the table; exit 0 when every cell passed, else 1."""
    try:
        from ..sim.robustness import grid, robustness
    except ImportError as exc:
        raise UsageError(f'robustness needs the mujoco package ({exc})') from None
    plan = _plan(args)
    outs = [_open_out(path, option) for path, option in ((args.out, '--out'),
                                                         (args.figure, '--figure')) if path]
    for stream in outs:
        stream.close()
    total = len(grid(plan, args.quick))
    print(f'biped_gait: robustness of the walk ({walk_summary(plan)}): {total} cells on '
          f'{args.jobs} processes', file=sys.stderr, flush=True)

    def progress(done, result):
        error = result.base_error_m
        print(f'biped_gait: [{done}/{total}] {result.cell.name}: {result.verdict()}, base error '
              f'{1000.0 * error:.1f} mm' + (f' ({result.fall_reason})' if result.fell else ''),
              file=sys.stderr, flush=True)

    report = robustness(plan, args.quick, args.jobs, progress)
    print(report.table())
    if args.out:
        with open(args.out, 'w', encoding='utf-8') as stream:
            json.dump(report.to_mapping(), stream, indent=2, allow_nan=False)
            stream.write('\n')
    if args.figure:
        write_figure(report, args.figure)
    return 0 if report.passed else 1


BAG_HELP = 'the bag folder (with metadata.yaml), or the .mcap / .db3 file in it'


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of ``biped_gait``; every option has a help text."""
    plan_options = _Parser(add_help=False)
    plan_options.add_argument('--params', metavar='F.yaml',
                              help="the node's params file (gait_planner: ros__parameters:)")
    plan_options.add_argument('-p', action='append', metavar='name:=value',
                              help='override a parameter (ROS syntax, repeatable)')
    poses = _Parser(add_help=False)
    for option, what in (('--start', 'where the robot stands (default 0 0 0)'),
                         ('--goal', 'where the hip comes to rest (default: walk.num_steps '
                          'steps ahead)')):
        poses.add_argument(option, type=float, nargs=3, default=None,
                           metavar=('X', 'Y', 'YAW'), help=f'{what}: m, m, rad')
    poses.add_argument('--cmd-vel', metavar='"T VX VY WZ; ..."', default=None,
                       help='a velocity walk instead of a goal: each command (m/s, m/s, '
                       'rad/s) holds from time T (s) to the next; the last must be 0 0 0')
    common = _Parser(add_help=False, parents=[plan_options])
    common.add_argument('--rate', type=float, default=1000.0, metavar='HZ',
                        help='CSV sampling rate (default 1000, at most 100000)')
    parser = _Parser(prog='biped_gait', description='The offline tool of biped_gait_planner: '
                     'plans, CSV files, figures, bags; no ROS needed.')
    sub = parser.add_subparsers(dest='command', required=True, parser_class=_Parser,
                                metavar='COMMAND', help='what to do (COMMAND -h for its options)')
    for name, func, text in (('step', cmd_step, "the paper's single step as CSV"),
                             ('walk', cmd_walk, 'the whole walk as CSV')):
        p = sub.add_parser(name, parents=[common] + [poses] * (name == 'walk'),
                           help=f'{text}; prints a one-line summary',
                           description=f'Write {text}; print one line: file, rows, duration'
                           + (', ZMP margins (sink and slip with walk.contact knots)'
                              if name == 'walk' else '') + '.')
        p.add_argument('--out', required=True, metavar='F.csv', help='the CSV file to write')
        p.set_defaults(func=func)
    p = sub.add_parser('figures', parents=[common], help="the paper's figures and more",
                       description='Write the figures; print the path of each file on stdout '
                       'as soon as it is written (about a minute in all).')
    p.add_argument('--out', required=True, metavar='DIR',
                   help='folder of the PNGs and the GIF (created if needed)')
    p.set_defaults(func=cmd_figures)
    p = sub.add_parser('optimize', parents=[plan_options], help='hip offsets for the best margin',
                       description='Print the hip offsets of the best ZMP margin of the '
                       "sagittal walk (the paper's x_sd, x_ed; walk.lateral false) as a params "
                       'YAML that --params and the node accept (margins as comments).')
    p.add_argument('--out', default=None, metavar='F.yaml',
                   help='also write what is printed to this file')
    p.add_argument('--json', action='store_true',
                   help='print one JSON object (liftoff_offset_m, touchdown_offset_m, '
                   'margin_m, initial_margin_m) instead of YAML')
    p.set_defaults(func=cmd_optimize)
    p = sub.add_parser('verify', help='re-plan bags and compare their samples',
                       description='Re-plan the walk stored in each bag and compare every '
                       'sample; one PASS or FAIL line per bag (exit 0 all pass, 1 a bag '
                       'differs or cannot be read: its line says why, e.g. try recover).')
    p.add_argument('bags', nargs='+', metavar='BAG', help=BAG_HELP + ' (one or more)')
    p.add_argument('--json', default=None, metavar='FILE',
                   help='also write a JSON summary (per bag and totals) to FILE; '
                   '"-" prints it on stdout instead of the lines')
    p.set_defaults(func=cmd_verify)
    p = sub.add_parser('replay', help='republish a bag with its timing and QoS')
    p.add_argument('bag', help=BAG_HELP)
    p.add_argument('--rate', type=float, default=1.0, help='playback speed factor')
    p.add_argument('--loop', action='store_true', help='replay until interrupted')
    p.set_defaults(func=cmd_replay)
    p = sub.add_parser('recover', help='salvage a bag whose writer was killed')
    p.add_argument('bag', help='the damaged bag folder (no metadata.yaml, or a cut file)')
    p.add_argument('--out', default=None, metavar='DIR',
                   help='folder of the recovered bag (default: BAG_recovered)')
    p.set_defaults(func=cmd_recover)
    p = sub.add_parser('simulate', parents=[plan_options, poses],
                       help='play the walk on the URDF in MuJoCo (exit 1: fell)',
                       description='Simulate the walk; a start line and progress go to '
                       'stderr, the report to stdout.')
    p.add_argument('--out', default=None, metavar='F.json', help='write the report as JSON')
    p.add_argument('--kp', type=float, metavar='N_M_PER_RAD',
                   help='servo stiffness of every joint (default 2000)')
    p.add_argument('--kv', type=float, metavar='N_M_S_PER_RAD',
                   help='servo damping of every joint (default: critical, 2 sqrt(kp I) with I '
                   "the joint's inertia of the initial pose, rotor included)")
    p.add_argument('--torsion', type=float, metavar='M',
                   help='torsional friction of the soles (default 0.02 m)')
    p.add_argument('--friction', type=float, metavar='MU',
                   help='sliding friction of the ground and the soles (default 1)')
    p.add_argument('--no-feedforward', dest='feedforward', action='store_false',
                   help='servos without the planned efforts (feedback only)')
    p.add_argument('--push', type=float, nargs=4, default=None,
                   metavar=('FX', 'FY', 'T0', 'DURATION'),
                   help='a force (FX forward, FY left; N) on the pelvis from walk time T0 '
                   'for DURATION (s)')
    p.set_defaults(func=cmd_simulate)
    add_robustness_parser(sub, [plan_options, poses], cmd_robustness)
    return parser


def main(argv=None) -> int:
    """Run ``biped_gait``; return the exit status."""
    try:
        args = build_parser().parse_args(argv)
        return args.func(args)
    except (ParameterError, PlanningError, UsageError) as exc:
        print(f'biped_gait: error: {exc}', file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: B902 - bag errors and the like: one line, not a traceback
        from ..bag.errors import BagError
        if isinstance(exc, BagError):
            print(f'biped_gait: error: {exc}', file=sys.stderr)
            return 2
        raise


if __name__ == '__main__':
    sys.exit(main())
