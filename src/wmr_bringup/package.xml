<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>wmr_bringup</name>
  <version>0.1.0</version>
  <description>The bring-up of the graph: its nodes, their parameter files, start and stop order and readiness, in two layouts (every node its own process, or the control loop composed in one process).</description>
  <maintainer email="maintainers@wmr-hybrid-control.org">WMR hybrid-control maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>wmr_common</exec_depend>
  <exec_depend>wmr_scenario</exec_depend>
  <exec_depend>wmr_tools</exec_depend>
  <exec_depend>wmr_bag</exec_depend>
  <exec_depend>wmr_dynamics_sim</exec_depend>
  <exec_depend>wmr_trajectory</exec_depend>
  <exec_depend>wmr_controllers</exec_depend>
  <exec_depend>wmr_supervisor</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
