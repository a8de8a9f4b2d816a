<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>backhoe_bag</name>
  <version>0.1.0</version>
  <description>Recording the backhoe suite to rosbag2/MCAP bags, and the tools around them.</description>
  <maintainer email="backhoe-lab@example.org">Backhoe lab</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>backhoe_interfaces</exec_depend>
  <exec_depend>backhoe_dynamics</exec_depend>
  <exec_depend>backhoe_kinematics</exec_depend>
  <exec_depend>backhoe_ros</exec_depend>
  <exec_depend>backhoe_teleop</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>mcap-ros2-support</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
