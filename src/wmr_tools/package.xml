<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>wmr_tools</name>
  <version>0.1.0</version>
  <description>The tools beside a run: the scenario monitor, the live view (the graph in Foxglove) and the Foxglove layout.</description>
  <maintainer email="maintainers@wmr-hybrid-control.org">WMR hybrid-control maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>wmr_common</exec_depend>
  <exec_depend>wmr_bag</exec_depend>
  <exec_depend>wmr_supervisor</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <!-- foxglove (the live view's WebSocket server, PyPI foxglove-sdk) has no rosdep key:
       requirements.txt installs it. -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
