<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>csad_bringup</name>
  <version>0.1.0</version>
  <description>The closed loop: profiles, the offline twin, the thesis campaign.</description>
  <maintainer email="csad-dp@example.org">csad-dp developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>csad_common</exec_depend>
  <exec_depend>csad_control</exec_depend>
  <exec_depend>csad_estimator</exec_depend>
  <exec_depend>csad_guidance</exec_depend>
  <exec_depend>csad_metrics</exec_depend>
  <exec_depend>csad_model</exec_depend>
  <exec_depend>csad_plant</exec_depend>
  <exec_depend>csad_thrusters</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>python3-distributed</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
