<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>wmr_scenario</name>
  <version>0.1.0</version>
  <description>The composition root: a run's configuration from the parameter files, the perturbed plant, and the offline runner (the graph in one loop, without ROS).</description>
  <maintainer email="maintainers@wmr-hybrid-control.org">WMR hybrid-control maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>wmr_common</exec_depend>
  <exec_depend>wmr_dynamics_sim</exec_depend>
  <exec_depend>wmr_trajectory</exec_depend>
  <exec_depend>wmr_controllers</exec_depend>
  <exec_depend>wmr_supervisor</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
