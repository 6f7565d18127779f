<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>redundant_imu_fdi</name>
  <version>0.2.0</version>
  <description>
    Fault detection and isolation for redundant single-axis gyros: parity space, a
    two-stage Kalman filter for misalignment, scale-factor error and bias, and the
    Advanced SPRT (Kim, Yang, Shim, ICCAS 2003). Publishes a fused angular rate,
    per-sensor diagnostics and isolation events.
  </description>
  <maintainer email="maintainers@redundant-imu-fdi.invalid">redundant_imu_fdi maintainers</maintainer>
  <license>Apache-2.0</license>

  <depend>rclpy</depend>
  <depend>redundant_imu_fdi_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>std_msgs</depend>
  <depend>std_srvs</depend>
  <depend>diagnostic_msgs</depend>
  <depend>builtin_interfaces</depend>
  <depend>rcl_interfaces</depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-psutil</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <!-- rosbags, dask[distributed] (bag tools, Monte Carlo and fleet workers), pymavlink and
       pyulog (ArduPilot / PX4 log import), threadpoolctl (fleet's one BLAS thread) come from
       PyPI, pinned in requirements.lock -->

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-catkin-pkg</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-xdist</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
