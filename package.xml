<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>orni</name>
  <version>0.1.0</version>
  <description>orni orchestration layer: the `orni` CLI (batch runs, campaign, `orni run` launcher, replay, reports) and the embedded config (share/orni/config) for the Slow Hawk ornithopter SIL stack.</description>
  <maintainer email="orni@example.com">orni maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- The ROS packages orni_msgs, orni_sim and orni_control live in
       sub-directories; colcon stops crawling at this manifest, so they are
       listed as base paths in colcon_defaults.yaml (see README). -->
  <exec_depend>orni_msgs</exec_depend>
  <exec_depend>orni_sim</exec_depend>
  <exec_depend>orni_control</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
