<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hev_sim</name>
  <version>0.1.0</version>
  <description>Toyota Prius power-split HEV model, driving cycles, baselines (DP, ECMS, rule), cycle-player and vehicle-sim nodes.</description>
  <maintainer email="maintainers@hev-ems.invalid">hev-ems maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>hev_msgs_py</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
