<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>csad_model</name>
  <version>0.1.0</version>
  <description>The CSAD 3-DOF vessel model (Saeterdal 2018): M, C(nu), D(nu), nu_dot, R(psi), ssa, RK4.</description>
  <maintainer email="csad-dp@example.org">csad-dp developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
