<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rover_nodes</name>
  <version>0.1.0</version>
  <description>The ROS 2 nodes of the rocker-bogie rover suite: terrain server, simulator, traction controller, posture and force estimators, and the stack that runs them.</description>
  <maintainer email="rover-team@example.com">Rover team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rover_model</exec_depend>
  <exec_depend>rover_traction</exec_depend>
  <exec_depend>rover_msgs_py</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
