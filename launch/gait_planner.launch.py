"""
Launch the gait planner node, optionally with robot_state_publisher and RViz.

Usage::

    ros2 launch biped_gait_planner gait_planner.launch.py
    ros2 launch biped_gait_planner gait_planner.launch.py use_robot_state_publisher:=true
    ros2 launch biped_gait_planner gait_planner.launch.py use_rviz:=true params_file:=my.yaml

The node ``gait_planner`` reads ``config/table1.yaml`` from the package share unless
``params_file`` names another file. With ``use_robot_state_publisher:=true``,
robot_state_publisher loads ``urdf/biped_sagittal.urdf`` and takes its joint states from
``/gait_planner/joint_setpoints`` (its ``joint_states`` topic is remapped there).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

PACKAGE = 'biped_gait_planner'


def generate_launch_description():
    """
    Return the launch description of the gait planner.

    Returns
    -------
    launch.LaunchDescription
        The node ``gait_planner`` and, on request, robot_state_publisher and rviz2.

    """
    share = get_package_share_directory(PACKAGE)
    params_file = os.path.join(share, 'config', 'table1.yaml')
    urdf_file = os.path.join(share, 'urdf', 'biped_sagittal.urdf')
    rviz_file = os.path.join(share, 'rviz', 'gait.rviz')
    with open(urdf_file, encoding='utf-8') as stream:
        robot_description = stream.read()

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
        ),
        Node(
            package='robot_state_publisher',
            executable='robot_state_publisher',
            name='robot_state_publisher',
            output='screen',
            parameters=[{'robot_description': ParameterValue(robot_description,
                                                             value_type=str)}],
            remappings=[('joint_states', '/gait_planner/joint_setpoints')],
            condition=IfCondition(LaunchConfiguration('use_robot_state_publisher')),
        ),
        Node(
            package='rviz2',
            executable='rviz2',
            name='rviz2',
            output='screen',
            arguments=['-d', rviz_file],
            condition=IfCondition(LaunchConfiguration('use_rviz')),
        ),
    ])
