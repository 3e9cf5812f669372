"""
The parameter table of ``docs/node.md``, generated from the parameter model.

The table is made from :data:`core.params.PARAMETER_SPECS` (every parameter of the core and the
node) and the node-only :data:`ros.parameters.NODE_ONLY_SPECS`: name, paper symbol, default,
unit, rule and description. The single-value rules are the specs' own (:attr:`ParamSpec.rule`,
which the validator applies); the cross-parameter rules are :data:`CROSS_RULES`. The node's
``--help`` prints the same rows.

Regenerate the table in ``docs/node.md`` with ``make docs``, i.e.
``.venv/bin/python -m biped_gait_planner.paramdoc docs/node.md``; ``--check`` only compares
(exit 1 when the file is out of date).
"""

import argparse
import math
from pathlib import Path
import sys

from .core.params import NODE_ONLY_SPECS, PARAMETER_SPECS

BEGIN = ('<!-- BEGIN parameter table: generated from PARAMETER_SPECS and NODE_ONLY_SPECS by '
         '`make docs`; do not edit by hand -->')
END = '<!-- END parameter table -->'
HEADER = ('| name | paper | default | unit | rule | description |',
          '|---|---|---|---|---|---|')
_URDF = 'equal to the URDF with zmp.model multibody'
#: Rules that involve other parameters (``core.params.validate``, ``core.body``, the planner).
CROSS_RULES = {
    'timing.apex_time_s': 'timing.double_support_s < T_m < timing.step_period_s',
    'timing.step_period_s': '> timing.double_support_s',
    'timing.contact_overlap_s': '< timing.double_support_s',
    'swing.apex_x_m': 'strictly between the toe-off and the heel-strike ankle x of a step of '
                      '2 step.length_m',
    'swing.apex_height_m': 'above both contact ankle heights (toe-off, heel strike)',
    'step.max_length_m': '>= step.length_m',
    'hip.liftoff_offset_m': '< step.length_m / 2 with hip.mode offsets or optimized',
    'hip.touchdown_offset_m': '< step.length_m / 2 with hip.mode offsets or optimized',
    'hip.max_height_m': '>= hip.min_height_m',
    'leg.thigh_length_m': _URDF + '; the legs reach every planned pose',
    'leg.shank_length_m': _URDF + '; the legs reach every planned pose',
    'walk.via_velocities': '8 values',
    'mass.trunk_kg': _URDF,
    'mass.thigh_kg': _URDF,
    'mass.shank_kg': _URDF,
    'mass.foot_kg': _URDF,
    'terrain.foothold_heights_m': 'rough: one per foothold of the walk',
    'terrain.foothold_slopes_rad': 'each in (-pi/4, pi/4); rough: one per foothold',
    'terrain.obstacles_m': '3 values per box: x_start >= 0, length > 0, height > 0',
}


def _number(value):
    if isinstance(value, float) and math.isclose(value, math.pi / 2):
        return 'pi/2'
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, int) and value >= 2 ** 20 and value & (value - 1) == 0:
        return f'2^{value.bit_length() - 1}'
    return str(value)


def _default(value):
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(_number(v) for v in value) + ']'
    return _number(value)


def rule_of(spec) -> str:
    """Return the rule of one core parameter in words (range, choices, cross rules)."""
    parts = ['true, false' if spec.kind == 'bool' else spec.rule]
    parts.append(CROSS_RULES.get(spec.name, ''))
    if spec.read_only:
        parts.append('read-only')
    return '; '.join(p for p in parts if p)


def _cell(text):
    text = str(text) if text not in (None, '') else '-'
    return text.replace('|', '\\|')


def parameter_rows():
    """Return the table rows: (name, paper, default, unit, rule, description) per parameter."""
    rows = [(s.name, s.symbol, _default(s.default), s.unit, rule_of(s), s.description)
            for s in PARAMETER_SPECS]
    for name, (default, low, high, description) in NODE_ONLY_SPECS.items():
        rule = f'integer in [{_number(low)}, {_number(high)}]; read-only; node only'
        rows.append((name, '-', _default(default), '-', rule, description))
    return rows


def parameter_table() -> str:
    """Return the Markdown parameter table, between its BEGIN and END markers."""
    lines = [BEGIN, *HEADER]
    for row in parameter_rows():
        cells = [f'`{row[0]}`'] + [_cell(c) for c in row[1:]]
        cells[2] = f'`{row[2]}`'
        lines.append('| ' + ' | '.join(cells) + ' |')
    lines.append(END)
    return '\n'.join(lines) + '\n'


def update_text(text: str) -> str:
    """Return ``text`` with the part between the markers replaced by the current table."""
    start, end = text.find(BEGIN), text.find(END)
    if start < 0 or end < start:
        raise ValueError(f'the markers {BEGIN!r} ... {END!r} are missing')
    stop = text.find('\n', end)
    stop = len(text) if stop < 0 else stop + 1
    return text[:start] + parameter_table() + text[stop:]


def main(argv=None) -> int:
    """Rewrite (or with ``--check`` compare) the parameter table of a Markdown file."""
    parser = argparse.ArgumentParser(prog='python -m biped_gait_planner.paramdoc',
                                     description='regenerate the parameter table')
    parser.add_argument('file', type=Path, help='the Markdown file, e.g. docs/node.md')
    parser.add_argument('--check', action='store_true',
                        help='only compare: exit 1 when the table is out of date')
    args = parser.parse_args(argv)
    text = args.file.read_text(encoding='utf-8')
    new = update_text(text)
    if args.check:
        if new != text:
            print(f'{args.file}: the parameter table is out of date; run: make docs',
                  file=sys.stderr)
            return 1
        print(f'{args.file}: the parameter table is up to date')
        return 0
    if new != text:
        args.file.write_text(new, encoding='utf-8')
        print(f'{args.file}: parameter table rewritten ({len(parameter_rows())} parameters)')
    else:
        print(f'{args.file}: parameter table up to date ({len(parameter_rows())} parameters)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
