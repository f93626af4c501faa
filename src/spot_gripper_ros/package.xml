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

  <exec_depend>spot_gripper</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
