"""
The node's command line: ``--help``, and start-up errors as one line.

``gait_planner --help`` prints the usage and every parameter (name, default, unit, rule)
without starting anything. A params file rcl cannot read, or a ``-p`` that breaks a rule, is
reported as one line naming the file or the parameter (the node then exits with status 2).
"""

import os
import re

import yaml

from ..paramdoc import parameter_rows

USAGE = """usage: gait_planner [-h] [--ros-args [-p NAME:=VALUE ...] [--params-file FILE] ...]

Plan biped walks (Thant & Aye, cubic splines) and stream them: ~/plan (nav_msgs/GetPlan),
~/start and ~/stop (std_srvs/Trigger); setpoints on ~/setpoints and ~/joint_setpoints
(sensor_msgs/JointState), paths on ~/hip_path, ~/left_ankle_path, ~/right_ankle_path
(nav_msgs/Path), /diagnostics; every walk recorded to a bag in record.directory.
Ctrl-C (SIGINT) or SIGTERM stops it after the sample in flight; every bag is closed whole.

  -h, --help   print this text and the parameters, and exit

example: gait_planner --ros-args --params-file config/table1.yaml -p stream.rate_hz:=1000.0
"""


def wants_help(argv) -> bool:
    """Return True when ``-h`` or ``--help`` comes before ``--ros-args`` in ``argv[1:]``."""
    args = list(argv[1:])
    if '--ros-args' in args:
        args = args[:args.index('--ros-args')]
    return '-h' in args or '--help' in args


def help_text() -> str:
    """Return the usage and the parameter table (name, default, unit, rule, description)."""
    rows = parameter_rows()
    width = max(len(row[0]) for row in rows)
    lines = [USAGE, 'parameters (name, default, unit; rule: description), as in docs/node.md:']
    for name, _, default, unit, rule, description in rows:
        unit = '' if unit == '-' else f' {unit}'
        lines.append(f'  {name:<{width}}  {default}{unit}; {rule}: {description}')
    return '\n'.join(lines) + '\n'


def params_files(argv) -> list:
    """Return the files named by ``--params-file`` in ``argv``."""
    args = list(argv)
    return [args[i + 1] for i, arg in enumerate(args[:-1]) if arg == '--params-file']


def params_file_error(argv):
    """
    Return one line on the first params file that cannot be read as YAML, else None.

    Checked before ``rclpy.init``, whose parser would log its own lines and source locations.
    """
    for path in params_files(argv):
        if not os.path.isfile(path):
            return f'--params-file {path}: no such file'
        try:
            with open(path, encoding='utf-8') as stream:
                data = yaml.safe_load(stream)
        except OSError as exc:
            return f'--params-file {path}: cannot be read ({exc.strerror})'
        except yaml.YAMLError as exc:
            mark = getattr(exc, 'problem_mark', None)
            where = f' at line {mark.line + 1}' if mark is not None else ''
            problem = getattr(exc, 'problem', None) or str(exc).splitlines()[0]
            return f'--params-file {path}: not valid YAML{where} ({problem})'
        if not _node_mapping(data):
            return (f'--params-file {path}: not a ROS params file (it must map node names to '
                    '{ros__parameters: {name: value}}, e.g. gait_planner: ros__parameters: ...)')
    return None


def _node_mapping(data) -> bool:
    """Return True when ``data`` maps node names (or namespaces) to ``ros__parameters``."""
    if not isinstance(data, dict) or not data:
        return False
    for key, value in data.items():
        if not isinstance(key, str) or not isinstance(value, dict):
            return False
        if key != 'ros__parameters' and 'ros__parameters' not in value \
                and not _node_mapping(value):
            return False
    return True


def init_error_text(exc) -> str:
    """Return one line for an error of ``rclpy.init``, without rcl's source locations."""
    text = str(exc).replace('failed to initialize rcl: ', '')
    text = re.sub(r',? at /\S+:\d+', '', text)
    match = re.search(r"params file: '--params-file (.+?)'\. Error: (.*)", text)
    if match:
        return f'--params-file {match.group(1)}: not a valid ROS params file ({match.group(2)})'
    return text.splitlines()[0] if text else type(exc).__name__
