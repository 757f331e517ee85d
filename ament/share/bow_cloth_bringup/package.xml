<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>bow_cloth_bringup</name>
  <version>0.1.0</version>
  <description>The whole system: the co-transport run and its evaluation, recording, fault suite, benchmarks, bring-up demo and check, and the bow-cloth command.</description>
  <maintainer email="dev@bow-cloth.invalid">bow-cloth developers</maintainer>
  <license>Apache-2.0</license>

  <!-- our packages, ROS messages, then Python packages (rosdep keys; pip installs them from pyproject.toml) -->
  <exec_depend>bow_cloth_control</exec_depend>
  <exec_depend>bow_cloth_perception</exec_depend>
  <exec_depend>bow_cloth_planner</exec_depend>
  <exec_depend>bow_sim_bridge</exec_depend>
  <exec_depend>bow_robot_bridge</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-mcap-ros2-support-pip</exec_depend>
  <exec_depend>python3-general-robotics-toolbox-pip</exec_depend>
  <exec_depend>python3-urdf-parser-py</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
