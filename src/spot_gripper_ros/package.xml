<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>spot_gripper_ros</name>
  <version>0.1.0</version>
  <description>
    ROS 2 nodes of the SPOT tendon-driven gripper: marker bridge, joint estimator, joint
    controller, actuator bank, mock hardware, maneuver and recorder; launch files.
  </description>
  <maintainer email="spot-gripper@example.org">spot_gripper maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- every module the package imports, by its rosdep key (test/test_package_xml.py checks) -->
  <exec_depend>spot_gripper</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>     <!-- rosbags: the recorder -->
  <!-- the robot's tools, not imported: `ros2 launch`, `ros2 lifecycle`, `ros2 bag record` -->
  <exec_depend>ros2launch</exec_depend>
  <exec_depend>ros2lifecycle</exec_depend>
  <exec_depend>rosbag2</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
