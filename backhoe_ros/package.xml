<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>backhoe_ros</name>
  <version>0.1.0</version>
  <description>The ROS plumbing the backhoe suite's nodes share: start and stop, draining a queue, diagnostics, parameters with descriptors, the CDR codec of the 1 kHz messages.</description>
  <maintainer email="backhoe-lab@example.org">Backhoe lab</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
