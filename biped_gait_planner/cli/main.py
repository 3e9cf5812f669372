"""
The offline tool ``biped_gait`` (SPEC 10): plans, CSV files, figures, bags; no ROS needed.

Bad input is answered with one line on stderr that names the parameter, its value and the
rule, and exit status 2.
"""

import argparse
import json
import sys

import numpy as np

from ..core.errors import ParameterError, PlanningError
from ..core.legs import JOINT_NAMES
from ..core.params import load_params
from ..core.stability import optimize_offsets
from ..core.step import plan_step
from ..core.walk import CARTESIAN_CHANNELS, plan_walk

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


def _write_csv(path, header, table):
    try:
        np.savetxt(path, table, delimiter=',', header=','.join(header), comments='',
                   fmt='%.10g')
    except OSError as exc:
        raise ParameterError('--out', str(path), f'cannot be written ({exc.strerror})') from None


def _grid(duration_s, rate_hz):
    if not (np.isfinite(rate_hz) and 0.0 < rate_hz <= MAX_RATE_HZ):
        raise ParameterError('--rate', rate_hz, f'must be > 0 and <= {MAX_RATE_HZ:g} Hz')
    n = int(np.floor(duration_s * rate_hz + 1e-9)) + 1
    return np.arange(n) / rate_hz


def _params(args):
    return load_params(args.params, args.p or ())


def cmd_step(args):
    """Write the paper's single step as CSV."""
    plan = plan_step(_params(args))
    t = _grid(plan.duration_s, args.rate)
    values = plan.sample(t)                       # (n, 6, 3)
    table = np.column_stack([t, values.reshape(len(t), -1)])
    _write_csv(args.out, ['t'] + _columns(STEP_CHANNELS), table)
    return 0


def walk_table(plan, t):
    """Return the columns and rows of the ``walk`` CSV at times ``t``."""
    s = plan.sample(t)
    parts = [t[:, None]]
    for pos, vel, acc in ((s.position, s.velocity, s.acceleration),
                          (s.joint_position, s.joint_velocity, s.joint_acceleration)):
        parts.append(np.stack([pos, vel, acc], axis=-1).reshape(len(t), -1))
    parts.append(s.zmp_x_m[:, None])
    header = ['t'] + _columns(CARTESIAN_CHANNELS) + _columns(JOINT_NAMES) + ['zmp_x']
    return header, np.hstack(parts)


def cmd_walk(args):
    """Write the whole walk as CSV."""
    plan = plan_walk(_params(args))
    header, table = walk_table(plan, _grid(plan.duration_s, args.rate))
    _write_csv(args.out, header, table)
    return 0


def cmd_optimize(args):
    """Print the hip offsets that maximise the stability margin as JSON."""
    result = optimize_offsets(_params(args))
    print(json.dumps({'liftoff_offset_m': result.liftoff_offset_m,
                      'touchdown_offset_m': result.touchdown_offset_m,
                      'margin_m': result.margin_m, 'initial_margin_m': result.initial_margin_m}))
    return 0


def cmd_figures(args):
    """Write the paper's figures, the walk plots and the animation."""
    from .figures import write_figures
    for path in write_figures(_params(args), args.out):
        print(path)
    return 0


def cmd_verify(args):
    """Re-plan a bag's walk and compare every recorded sample."""
    from ..bag.verify import verify_bag
    result = verify_bag(args.bag)
    print(result.describe())
    return 0 if result.ok else 1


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
        from ..sim.simulate import simulate
    except ImportError as exc:
        raise UsageError(f'simulate needs the mujoco package ({exc})') from None
    plan = plan_walk(_params(args))
    out = None
    if args.out:
        try:
            out = open(args.out, 'w', encoding='utf-8')
        except OSError as exc:
            raise ParameterError('--out', args.out,
                                 f'cannot be written ({exc.strerror})') from None

    def progress(done_s, total_s):
        print(f'biped_gait: simulated {done_s:.0f} of {total_s:.1f} s', file=sys.stderr,
              flush=True)

    try:
        report = simulate(plan, progress=progress)
        if out is not None:
            json.dump(report.to_mapping(), out, indent=2)
            out.write('\n')
    finally:
        if out is not None:
            out.close()
    print(report.describe())
    return 1 if report.fell else 0


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of ``biped_gait``."""
    common = _Parser(add_help=False)
    common.add_argument('--params', metavar='F.yaml', help="the node's params file")
    common.add_argument('-p', action='append', metavar='name:=value',
                        help='override a parameter (ROS syntax, repeatable)')
    common.add_argument('--rate', type=float, default=1000.0, metavar='HZ',
                        help='CSV sampling rate (default 1000, at most 100000)')
    parser = _Parser(prog='biped_gait', description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest='command', required=True, parser_class=_Parser)
    for name, func, text in (('step', cmd_step, "the paper's single step as CSV"),
                             ('walk', cmd_walk, 'the whole walk as CSV')):
        p = sub.add_parser(name, parents=[common], help=text)
        p.add_argument('--out', required=True, metavar='F.csv')
        p.set_defaults(func=func)
    p = sub.add_parser('figures', parents=[common], help="the paper's figures and more")
    p.add_argument('--out', required=True, metavar='DIR')
    p.set_defaults(func=cmd_figures)
    p = sub.add_parser('optimize', parents=[common], help='hip offsets for the best margin')
    p.set_defaults(func=cmd_optimize)
    p = sub.add_parser('verify', help='re-plan a bag and compare its samples')
    p.add_argument('bag')
    p.set_defaults(func=cmd_verify)
    p = sub.add_parser('replay', help='republish a bag with its timing and QoS')
    p.add_argument('bag')
    p.add_argument('--rate', type=float, default=1.0, help='playback speed factor')
    p.add_argument('--loop', action='store_true', help='replay until interrupted')
    p.set_defaults(func=cmd_replay)
    p = sub.add_parser('recover', help='salvage a bag whose writer was killed')
    p.add_argument('bag')
    p.add_argument('--out', default=None, help='folder of the recovered bag')
    p.set_defaults(func=cmd_recover)
    p = sub.add_parser('simulate', help='play the walk on the URDF in MuJoCo (exit 1: fell)')
    p.add_argument('--params', metavar='F.yaml', help="the node's params file")
    p.add_argument('-p', action='append', metavar='name:=value',
                   help='override a parameter (ROS syntax, repeatable)')
    p.add_argument('--out', default=None, metavar='F.json', help='write the report as JSON')
    p.set_defaults(func=cmd_simulate)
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
