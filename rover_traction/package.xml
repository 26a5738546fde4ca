<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rover_traction</name>
  <version>0.1.0</version>
  <description>Traction control for rocker-bogie rovers, free of ROS: torque allocation from the quasi-static model, PI and fuzzy slip control, the closed-loop simulator and the Monte Carlo evaluation rover-eval.</description>
  <maintainer email="rover-team@example.com">Rover team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rover_model</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
