<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>wmr_robustness</name>
  <version>0.1.0</version>
  <description>Robustness studies: perturbed runs sampled from a study file, a compiled batch runner, and the Monte Carlo driver on dask.distributed.</description>
  <maintainer email="maintainers@wmr-hybrid-control.org">WMR hybrid-control maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>wmr_analysis</exec_depend>
  <exec_depend>wmr_common</exec_depend>
  <exec_depend>wmr_scenario</exec_depend>
  <exec_depend>wmr_controllers</exec_depend>
  <exec_depend>wmr_dynamics_sim</exec_depend>
  <exec_depend>wmr_supervisor</exec_depend>
  <exec_depend>wmr_trajectory</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- dask and distributed (dask.distributed, the Monte Carlo engine) have no rosdep key used
       here: requirements.txt pins them and scripts/setup.sh installs them from PyPI. Likewise
       numba (the batch runner's compiled kernel), pinned with the numpy it supports, and
       llvmlite (numba's code generator), pinned with numba; and optuna (the parameter search of
       scripts/tune.sh). -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
