<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>spot_gripper</name>
  <version>0.1.0</version>
  <description>
    Core of the SPOT tendon-driven gripper: kinematics from motion-capture markers, the CSTM
    model, the four joint controllers, the simulated plant, device protocols and analysis.
    Pure Python; never imports rclpy.
  </description>
  <maintainer email="spot-gripper@example.org">spot_gripper maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- every module the package imports, by its rosdep key (test/test_package_xml.py checks) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-serial</exec_depend>          <!-- serial: the servo port -->
  <exec_depend>dynamixel_sdk</exec_depend>           <!-- ros-jazzy-dynamixel-sdk -->
  <exec_depend>python3-rosbags-pip</exec_depend>     <!-- rosbags: bags without rosbag2 -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
