<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>csad_estimator</name>
  <version>0.1.0</version>
  <description>Frozen-signal-aware velocity estimator, lab-style bags and bag replay.</description>
  <maintainer email="csad-dp@example.org">csad-dp developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>csad_common</exec_depend>
  <exec_depend>csad_model</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
