<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>backhoe_teleop</name>
  <version>0.1.0</version>
  <description>Haptic teleoperation of the backhoe: stylus pose to cylinder setpoints, and force feedback.</description>
  <maintainer email="backhoe-lab@example.org">Backhoe lab</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>backhoe_interfaces</exec_depend>
  <exec_depend>backhoe_kinematics</exec_depend>
  <exec_depend>backhoe_ros</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
