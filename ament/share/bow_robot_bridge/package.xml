<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>bow_robot_bridge</name>
  <version>0.1.0</version>
  <description>The physical Baxter-On-Wheels: the lab's Robot Raconteur hosts (arms, head, Kinect v2) and the wheelchair's commanded odometry as the fake BOW's topics, with stand-ins of the hosts for rehearsal.</description>
  <maintainer email="dev@bow-cloth.invalid">bow-cloth developers</maintainer>
  <license>Apache-2.0</license>

  <!-- our packages, ROS messages, then Python packages (rosdep keys; pip installs them from pyproject.toml) -->
  <exec_depend>bow_cloth_control</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>robotraconteur</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
