<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rover_sim_node</name>
  <version>0.1.0</version>
  <description>ROS 2 nodes that simulate a rocker-bogie rover on terrain and run its traction control.</description>
  <maintainer email="rover-team@example.com">Rover team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rover_model</exec_depend>
  <exec_depend>rover_traction</exec_depend>
  <exec_depend>rover_msgs_py</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
