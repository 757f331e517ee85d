<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>bow_cloth_control</name>
  <version>0.1.0</version>
  <description>The robot-side core: interface contract, message conversions, kinematics, task frame (eq. 1), task controller (eqs. 5-7) and whole-body QP (eqs. 8-11) nodes.</description>
  <maintainer email="dev@bow-cloth.invalid">bow-cloth developers</maintainer>
  <license>Apache-2.0</license>

  <!-- our packages, ROS messages, then Python packages (rosdep keys; pip installs them from pyproject.toml) -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>proxsuite</exec_depend>
  <exec_depend>python3-numba-pip</exec_depend>
  <exec_depend>python3-general-robotics-toolbox-pip</exec_depend>
  <exec_depend>python3-urdf-parser-py</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
