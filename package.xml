<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>redundant_imu_fdi</name>
  <version>0.1.0</version>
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
  <depend>lifecycle_msgs</depend>
  <depend>builtin_interfaces</depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
