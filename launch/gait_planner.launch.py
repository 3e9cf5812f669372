"""
Launch the gait planner node, optionally with robot_state_publisher and RViz.

Usage::

    ros2 launch biped_gait_planner gait_planner.launch.py
    ros2 launch biped_gait_planner gait_planner.launch.py use_robot_state_publisher:=true
    ros2 launch biped_gait_planner gait_planner.launch.py use_rviz:=true params_file:=my.yaml
    ros2 launch biped_gait_planner gait_planner.launch.py stream.rate_hz:=50.0 walk.lateral:=false

The node ``gait_planner`` reads ``config/table1.yaml`` from the package share unless
``params_file`` names another file. The launch arguments named as the node's parameters
(:data:`PARAMETER_ARGUMENTS`, e.g. ``stream.rate_hz``) are given to the node over the params
file; left empty (their default) the file's value, or the parameter's default, stays.

Before anything starts, the arguments are checked as the node would check them: a
``params_file`` that does not exist, is a directory, is not YAML or not a ROS params file, a
boolean argument other than ``true``/``false`` (``True``/``False`` too), a parameter argument
of the wrong type, and a value (in the file or given) that breaks a rule of the package's
parameter model (``GaitParams.from_mapping``, the node's own check) end the launch before
any node starts: launch prints ``[ERROR] [launch]: Caught exception in launch (see debug for
traceback): <one line naming the argument or the file, the value and the rule>`` and
``ros2 launch`` exits 1. The node's own integer parameters (``stream.realtime_priority``, ...)
are left to the node.

With ``use_robot_state_publisher:=true``, robot_state_publisher loads the robot of the walk
the node plans: ``urdf/biped.urdf`` (twelve joints, with hip yaw) when ``walk.lateral`` is
true (the argument, else ``params_file``, else the parameter's default), else
``urdf/biped_sagittal.urdf`` (six joints); it takes
its joint states from ``/gait_planner/joint_setpoints`` (its ``joint_states`` topic is
remapped there). Changing ``walk.lateral`` while the node runs does not change its model.
An optional node whose package is not installed is not started, and the launch says so in
one line. When gait_planner exits, the whole launch shuts down; when it exits with an error
(status 2: a start-up error it printed on stderr), the launch's last error line names it,
its exit code and that line, and ``ros2 launch`` exits 1.
"""

import os
import signal
from typing import Callable, Optional

from ament_index_python.packages import get_package_share_directory, PackageNotFoundError
from biped_gait_planner.core.errors import ParameterError
from biped_gait_planner.core.params import GaitParams, NODE_ONLY, SPEC_BY_NAME
from biped_gait_planner.ros.command_line import params_file_error
from launch import LaunchDescription
from launch.actions import (DeclareLaunchArgument, LogInfo, OpaqueFunction,
                            RegisterEventHandler, Shutdown)
from launch.event_handlers import OnProcessIO
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
import yaml

PACKAGE = 'biped_gait_planner'
NODE = 'gait_planner'
#: The optional nodes: launch argument -> (package, executable).
OPTIONAL = {'use_robot_state_publisher': ('robot_state_publisher', 'robot_state_publisher'),
            'use_rviz': ('rviz2', 'rviz2')}
#: The robot of each kind of walk (walk.lateral true: 3D; false: sagittal).
URDF_FILES = {True: 'biped.urdf', False: 'biped_sagittal.urdf'}
#: The sections of a params file that apply to the node, the node's own last (it wins).
NODE_SECTIONS = ('/**', '**', '/gait_planner', 'gait_planner')
#: The node's parameters that are launch arguments too (empty: as in params_file).
PARAMETER_ARGUMENTS = ('stream.rate_hz', 'stream.frame_id', 'stream.autostart', 'walk.lateral',
                       'walk.plan_on_startup', 'record.enabled', 'record.directory')
#: The words a boolean launch argument accepts.
BOOLEANS = {'true': True, 'false': False, 'True': True, 'False': False}
#: Parameters every rclpy node has; the node accepts them in a params file.
ROS_PARAMETERS = ('use_sim_time', 'start_type_description_service')
#: Longest stderr line of the node kept for the launch's error line.
MAX_LINE = 2000


class LaunchArgumentError(RuntimeError):
    """A launch argument, or the params file it names, that the node would refuse."""


class NodeExitError(RuntimeError):
    """gait_planner exited with an error: launch logs it last and exits 1."""


def _flat(mapping: dict, prefix: str = '') -> dict:
    """Return a nested parameter mapping with dotted names (``walk: {lateral: x}``)."""
    out = {}
    for key, value in mapping.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            out.update(_flat(value, name + '.'))
        else:
            out[name] = value
    return out


def params_file_problem(path: str) -> Optional[str]:
    """
    Return one line on a ``params_file`` the node cannot read, else None.

    The YAML and layout rules are the node's own (``ros.command_line.params_file_error``).
    """
    if not os.path.exists(path):
        return f'params_file:={path}: no such file (it must name a YAML params file)'
    if os.path.isdir(path):
        return f'params_file:={path}: is a directory (it must name a YAML params file)'
    error = params_file_error(['--params-file', path])
    if error is not None:
        return error.replace('--params-file ', 'params_file:=', 1)
    return None


def file_parameters(path: str) -> dict:
    """Return the node's parameters in the params file ``path`` by dotted name."""
    with open(path, encoding='utf-8') as stream:
        data = yaml.safe_load(stream)
    values = {}
    for section in NODE_SECTIONS:
        params = data.get(section) if isinstance(data, dict) else None
        params = params.get('ros__parameters') if isinstance(params, dict) else None
        if isinstance(params, dict):
            values.update(_flat(params))
    return values


def boolean_argument(name: str, text: str) -> bool:
    """Return the value of a boolean launch argument, or raise LaunchArgumentError."""
    if text not in BOOLEANS:
        raise LaunchArgumentError(f'{name}:={text}: must be true or false (or True, False)')
    return BOOLEANS[text]


def parameter_arguments(context) -> dict:
    """
    Return the parameter arguments given: name -> (text, value of the parameter's type).

    Raises
    ------
    LaunchArgumentError
        For a value that is not of the parameter's type (a number, true or false).

    """
    given = {}
    for name in PARAMETER_ARGUMENTS:
        text = LaunchConfiguration(name).perform(context)
        if text == '':
            continue
        spec = SPEC_BY_NAME[name]
        if spec.kind == 'bool':
            value = boolean_argument(name, text)
        elif spec.kind == 'float':
            try:
                value = float(text)
            except ValueError:
                raise LaunchArgumentError(
                    f'{name}:={text}: must be a number ({spec.unit}, {spec.rule})') from None
        else:
            value = text
        given[name] = (text, value)
    return given


def checked_parameters(params_file: str, given: dict) -> GaitParams:
    """
    Return the node's parameters: the file's with the arguments ``given`` over them.

    They are validated by ``GaitParams.from_mapping``, as the node validates them.

    Raises
    ------
    LaunchArgumentError
        Naming the argument (or the file), the parameter, the value and the rule.

    """
    values = {name: value for name, value in file_parameters(params_file).items()
              if name not in NODE_ONLY and name not in ROS_PARAMETERS}
    values.update((name, value) for name, (_, value) in given.items())
    try:
        return GaitParams.from_mapping(values)
    except ParameterError as exc:
        if exc.name in given:
            raise LaunchArgumentError(f'{exc.name}:={given[exc.name][0]}: {exc.rule}') from None
        arguments = ' '.join(f'{name}:={text}' for name, (text, _) in given.items())
        with_arguments = f' (with {arguments})' if arguments else ''
        raise LaunchArgumentError(f'params_file:={params_file}: {exc}{with_arguments}') from None


class StderrTail:
    """Keep the last line a process wrote on stderr (``OnProcessIO`` on_stderr)."""

    def __init__(self) -> None:
        self.line, self._pending = '', ''

    def on_stderr(self, event) -> None:
        """Take a chunk of the process's stderr (``event.text``, bytes)."""
        lines = (self._pending + event.text.decode(errors='replace')).split('\n')
        self._pending = lines.pop()[-MAX_LINE:]
        for line in reversed(lines):
            if line.strip():
                self.line = line.strip()[-MAX_LINE:]
                break

    def last(self) -> str:
        """Return the last non-empty line (one not ended by a newline counts)."""
        return self._pending.strip() or self.line


def exit_handler(tail: StderrTail) -> Callable:
    """
    Return the ``on_exit`` of gait_planner: shut down on 0, else raise NodeExitError.

    Launch catches the exception, logs ``Caught exception in launch ...: <message>``, shuts
    the other nodes down and ``ros2 launch`` exits 1.
    """
    def on_exit(event, context) -> list:
        code = event.returncode
        if code == 0:
            return [Shutdown(reason=f'{NODE} exited')]
        how = f'code {code}'
        if code < 0:
            try:
                how += f' (killed by {signal.Signals(-code).name})'
            except ValueError:
                pass
        line = tail.last()
        where = f'[{event.process_name}]'
        if line:
            raise NodeExitError(f'{NODE} exited with {how}: {line} (its last line on '
                                f'stderr, printed above as {where})')
        raise NodeExitError(f'{NODE} exited with {how}; its reason is on its stderr, printed '
                            f'above as {where} lines')
    return on_exit


def _installed(package: str) -> bool:
    """Return True when ``package`` is in the ament index (installed and sourced)."""
    try:
        get_package_share_directory(package)
    except PackageNotFoundError:
        return False
    return True


def _optional_nodes(context, share: str, lateral: bool) -> list:
    """
    Return the optional nodes asked for whose packages are installed, else a log line each.

    A node whose package is missing would make launch fail after gait_planner has started
    (leaving it running, recording, with no parent): it is left out and said so instead.
    """
    urdf_file = os.path.join(share, 'urdf', URDF_FILES[lateral])
    rviz_file = os.path.join(share, 'rviz', 'gait.rviz')
    with open(urdf_file, encoding='utf-8') as stream:
        robot_description = stream.read()
    options = {
        'use_robot_state_publisher': {
            'parameters': [{'robot_description': ParameterValue(robot_description,
                                                                value_type=str)}],
            'remappings': [('joint_states', '/gait_planner/joint_setpoints')]},
        'use_rviz': {'arguments': ['-d', rviz_file]},
    }
    actions = []
    for argument, (package, executable) in OPTIONAL.items():
        if not boolean_argument(argument, LaunchConfiguration(argument).perform(context)):
            continue
        if not _installed(package):
            actions.append(LogInfo(msg=f'{argument}:=true but the package {package} is not '
                                       f'installed: {executable} is not started '
                                       f'(install ros-jazzy-{package.replace("_", "-")})'))
            continue
        actions.append(Node(package=package, executable=executable, name=executable,
                            output='screen', **options[argument]))
    return actions


def launch_nodes(context, share: str) -> list:
    """
    Check every launch argument, then return the nodes to start (OpaqueFunction).

    Raises
    ------
    LaunchArgumentError
        Before any node starts, for an argument or params file the node would refuse.

    """
    for argument in OPTIONAL:
        boolean_argument(argument, LaunchConfiguration(argument).perform(context))
    params_file = LaunchConfiguration('params_file').perform(context)
    problem = params_file_problem(params_file)
    if problem is not None:
        raise LaunchArgumentError(problem)
    given = parameter_arguments(context)
    params = checked_parameters(params_file, given)
    overrides = {name: ParameterValue(value, value_type=str) if isinstance(value, str)
                 else value for name, (_, value) in given.items()}
    tail = StderrTail()
    node = Node(
        package=PACKAGE,
        executable=NODE,
        name=NODE,
        output='screen',
        parameters=[params_file] + ([overrides] if overrides else []),
        on_exit=exit_handler(tail),
    )
    return [RegisterEventHandler(OnProcessIO(target_action=node, on_stderr=tail.on_stderr)),
            node, *_optional_nodes(context, share, params.walk.lateral)]


def _parameter_description(name: str) -> str:
    """Return the description of a parameter argument, from the parameter model."""
    spec = SPEC_BY_NAME[name]
    unit = '' if spec.unit in ('', '-') else f', {spec.unit}'
    rule, default = spec.rule, spec.default
    if spec.kind == 'bool':
        rule, default = 'true or false', str(default).lower()
    return (f'ROS parameter {name} of {NODE}: {spec.description} ({rule}{unit}; default '
            f'{default}); empty: as in params_file')


def generate_launch_description() -> LaunchDescription:
    """
    Return the launch description of the gait planner.

    Returns
    -------
    launch.LaunchDescription
        The launch arguments, then an OpaqueFunction that checks them and starts the node
        ``gait_planner`` and, on request, robot_state_publisher and rviz2 (each only when
        its package is installed). When gait_planner exits, the launch shuts down.

    """
    share = get_package_share_directory(PACKAGE)
    params_file = os.path.join(share, 'config', 'table1.yaml')
    arguments = [
        DeclareLaunchArgument(
            'params_file', default_value=params_file,
            description='ROS parameters file of the node gait_planner (must exist and be '
                        'YAML; checked before anything starts)'),
        DeclareLaunchArgument(
            'use_robot_state_publisher', default_value='false',
            description='true or false: also start robot_state_publisher with the robot of '
                        'the walk: urdf/biped.urdf when walk.lateral is true, else '
                        'urdf/biped_sagittal.urdf'),
        DeclareLaunchArgument(
            'use_rviz', default_value='false',
            description='true or false: also start rviz2 with rviz/gait.rviz'),
    ]
    arguments += [DeclareLaunchArgument(name, default_value='',
                                        description=_parameter_description(name))
                  for name in PARAMETER_ARGUMENTS]
    return LaunchDescription([*arguments, OpaqueFunction(function=launch_nodes, args=[share])])
