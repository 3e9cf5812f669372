<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>biped_gait_planner</name>
  <version>0.2.0</version>
  <description>
    Walking patterns for a planar biped robot with cubic polynomial and cubic spline
    interpolation (Thant and Aye, after Huang et al. 2001): a planning core without ROS,
    the offline tool biped_gait and the streaming node gait_planner.
  </description>
  <maintainer email="biped-gait-planner@example.com">biped_gait_planner developers</maintainer>
  <license>Apache-2.0</license>

  <!-- The node -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>

  <!-- The planning core, bags and figures -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- rosbags is on PyPI only and has no rosdistro key yet: install it with pip
       (pip install rosbags) and give rosdep the skip-keys option for python3-rosbags-pip. -->
  <exec_depend>python3-rosbags-pip</exec_depend>

  <!-- launch/gait_planner.launch.py (robot_state_publisher only with
       use_robot_state_publisher:=true,
       rviz2 only with use_rviz:=true) -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>robot_state_publisher</exec_depend>
  <exec_depend>rviz2</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <!-- test/test_urdf.py also needs yourdfpy (PyPI only): `pip install yourdfpy`. -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
