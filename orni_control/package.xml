<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>orni_control</name>
  <version>0.1.0</version>
  <description>MRAC adaptive pitch-rate controller (reference model, PI/PD, dynamic inverse, Adaptive Bias Corrector, lateral loop) and pilot command generator, as pure numpy cores and thin rclpy nodes (mrac, pilot).</description>
  <maintainer email="orni@example.com">orni maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>orni_msgs</exec_depend>
  <exec_depend>orni_sim</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
