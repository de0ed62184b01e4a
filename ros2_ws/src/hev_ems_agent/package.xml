<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hev_ems_agent</name>
  <version>0.1.0</version>
  <description>DDPG energy-management agent: exploration noises, transfer, batched trainer, metrics, and the ems_agent node.</description>
  <maintainer email="maintainers@hev-ems.invalid">hev-ems maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>hev_sim</exec_depend>
  <exec_depend>hev_msgs_py</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
