<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>wmr_common</name>
  <version>0.1.0</version>
  <description>Shared parameter schema machinery, numeric message conventions and node support for the WMR workspace.</description>
  <maintainer email="maintainers@wmr-hybrid-control.org">WMR hybrid-control maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- numba (the step rules compiled: wmr_common.numeric) has no rosdep key used here:
       requirements.txt pins it with the numpy it supports, and llvmlite, its code generator, with
       it; scripts/setup.sh installs both from PyPI. -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
