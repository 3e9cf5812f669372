"""
Launch the gait planner node, optionally with robot_state_publisher and RViz.

Usage::

    ros2 launch biped_gait_planner gait_planner.launch.py
    ros2 launch biped_gait_planner gait_planner.launch.py use_robot_state_publisher:=true
    ros2 launch biped_gait_planner gait_planner.launch.py use_rviz:=true params_file:=my.yaml

The node ``gait_planner`` reads ``config/table1.yaml`` from the package share unless
``params_file`` names another file. With ``use_robot_state_publisher:=true``,
robot_state_publisher loads ``urdf/biped_sagittal.urdf`` and takes its joint states from
``/gait_planner/joint_setpoints`` (its ``joint_states`` topic is remapped there). An optional
node whose package is not installed is not started, and the launch says so in one line; when
gait_planner exits, the whole launch shuts down.
"""

import os

from ament_index_python.packages import get_package_share_directory, PackageNotFoundError
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, LogInfo, OpaqueFunction, Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

PACKAGE = 'biped_gait_planner'
#: The optional nodes: launch argument -> (package, executable).
OPTIONAL = {'use_robot_state_publisher': ('robot_state_publisher', 'robot_state_publisher'),
            'use_rviz': ('rviz2', 'rviz2')}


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
    urdf_file = os.path.join(share, 'urdf', 'biped_sagittal.urdf')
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
            description='Also start robot_state_publisher with urdf/biped_sagittal.urdf'),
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
