"""
Launch the gait planner node, optionally with robot_state_publisher and RViz.

Usage::

    ros2 launch biped_gait_planner gait_planner.launch.py
    ros2 launch biped_gait_planner gait_planner.launch.py use_robot_state_publisher:=true
    ros2 launch biped_gait_planner gait_planner.launch.py use_rviz:=true params_file:=my.yaml

The node ``gait_planner`` reads ``config/table1.yaml`` from the package share unless
``params_file`` names another file. With ``use_robot_state_publisher:=true``,
robot_state_publisher loads the robot of the walk the node plans: ``urdf/biped.urdf`` (twelve
joints, with hip yaw) when ``walk.lateral`` is true in ``params_file`` (or, not set there,
by the parameter's default), else ``urdf/biped_sagittal.urdf`` (six joints); it takes its joint
states from ``/gait_planner/joint_setpoints`` (its ``joint_states`` topic is remapped there).
Changing ``walk.lateral`` while the node runs does not change robot_state_publisher's model:
launch again with a params file that sets it. An optional node whose package is not
installed is not started, and the launch says so in one line; when gait_planner exits, the
whole launch shuts down.
"""

import os

from ament_index_python.packages import get_package_share_directory, PackageNotFoundError
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, LogInfo, OpaqueFunction, Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
import yaml

PACKAGE = 'biped_gait_planner'
#: The optional nodes: launch argument -> (package, executable).
OPTIONAL = {'use_robot_state_publisher': ('robot_state_publisher', 'robot_state_publisher'),
            'use_rviz': ('rviz2', 'rviz2')}
#: The robot of each kind of walk (walk.lateral true: 3D; false: sagittal).
URDF_FILES = {True: 'biped.urdf', False: 'biped_sagittal.urdf'}
#: The sections of a params file that apply to the node, the node's own last (it wins).
NODE_SECTIONS = ('/**', '**', '/gait_planner', 'gait_planner')


def _flat(mapping, prefix=''):
    """Return a nested parameter mapping with dotted names (``walk: {lateral: x}``)."""
    out = {}
    for key, value in mapping.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            out.update(_flat(value, name + '.'))
        else:
            out[name] = value
    return out


def walk_lateral(params_file):
    """
    Return the node's ``walk.lateral``: from ``params_file``, else the parameter's default.

    A file that cannot be read counts as not setting it (the node reports the file itself).
    """
    try:
        with open(params_file, encoding='utf-8') as stream:
            data = yaml.safe_load(stream)
    except (OSError, yaml.YAMLError):
        data = None
    value = None
    for section in NODE_SECTIONS:
        params = (data or {}).get(section) if isinstance(data, dict) else None
        params = params.get('ros__parameters') if isinstance(params, dict) else None
        if isinstance(params, dict):
            value = _flat(params).get('walk.lateral', value)
    if isinstance(value, str):
        value = {'true': True, 'false': False}.get(value.strip().lower())
    if isinstance(value, bool):
        return value
    from biped_gait_planner.core.params import GaitParams
    return GaitParams().walk.lateral


def _installed(package):
    """Return True when ``package`` is in the ament index (installed and sourced)."""
    try:
        get_package_share_directory(package)
    except PackageNotFoundError:
        return False
    return True


def _optional_nodes(context, share):
    """
    Return the optional nodes asked for whose packages are installed, else a log line each.

    A node whose package is missing would make launch fail after gait_planner has started
    (leaving it running, recording, with no parent): it is left out and said so instead.
    """
    params_file = context.launch_configurations.get(
        'params_file', os.path.join(share, 'config', 'table1.yaml'))
    urdf_file = os.path.join(share, 'urdf', URDF_FILES[walk_lateral(params_file)])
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
        if context.launch_configurations.get(argument, 'false').lower() not in ('true', '1'):
            continue
        if not _installed(package):
            actions.append(LogInfo(msg=f'{argument}:=true but the package {package} is not '
                                       f'installed: {executable} is not started '
                                       f'(install ros-jazzy-{package.replace("_", "-")})'))
            continue
        actions.append(Node(package=package, executable=executable, name=executable,
                            output='screen', **options[argument]))
    return actions


def generate_launch_description():
    """
    Return the launch description of the gait planner.

    Returns
    -------
    launch.LaunchDescription
        The node ``gait_planner`` and, on request, robot_state_publisher and rviz2 (each
        only when its package is installed). When gait_planner exits, the launch shuts down.

    """
    share = get_package_share_directory(PACKAGE)
    params_file = os.path.join(share, 'config', 'table1.yaml')
    return LaunchDescription([
        DeclareLaunchArgument(
            'params_file', default_value=params_file,
            description='ROS parameters file of the node gait_planner'),
        DeclareLaunchArgument(
            'use_robot_state_publisher', default_value='false',
            description='Also start robot_state_publisher with the robot of the walk: '
                        'urdf/biped.urdf when walk.lateral is true, else '
                        'urdf/biped_sagittal.urdf'),
        DeclareLaunchArgument(
            'use_rviz', default_value='false',
            description='Also start rviz2 with rviz/gait.rviz'),
        Node(
            package=PACKAGE,
            executable='gait_planner',
            name='gait_planner',
            output='screen',
            parameters=[LaunchConfiguration('params_file')],
            on_exit=Shutdown(reason='gait_planner exited'),
        ),
        OpaqueFunction(function=_optional_nodes, args=[share]),
    ])
