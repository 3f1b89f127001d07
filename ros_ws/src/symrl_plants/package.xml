<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>symrl_plants</name>
  <version>0.1.0</version>
  <description>The plants of symrl: their specs (Ts, limits, outputs, starts), their dynamics (1-DOF arm, hopping robot; pure numpy) and the plant_sim simulator node.</description>
  <maintainer email="dev@symrl.example.org">symrl developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>symrl_msgs</exec_depend>
  <exec_depend>symrl_common</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
