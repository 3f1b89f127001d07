<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>symrl_demos</name>
  <version>0.1.0</version>
  <description>The stories of symrl end to end, as executables: demo (the simulated arm: collect, record, learn, control; online), rig (the pendulum rig or its emulator through the driver) and robot (a ros2_control robot through joint_bridge).</description>
  <maintainer email="dev@symrl.example.org">symrl developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>symrl_msgs</exec_depend>
  <exec_depend>symrl_common</exec_depend>
  <exec_depend>symrl_plants</exec_depend>
  <exec_depend>symrl_learning</exec_depend>
  <exec_depend>symrl_pendulum_driver</exec_depend>
  <exec_depend>symrl_ros2_control</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
