# Per-epoch state of redundant_imu_fdi. Arrays are sized by the number of gyros,
# in the order of sensor_names (accel_* arrays: accelerometers, accel_names).

std_msgs/Header header     # stamp of the sample-set; frame_id = body_frame_id
string mode                # "calibrating", "monitoring", "detection_only", "no_fdi"
string method              # "advanced", "modified", "glt", "px4", "nikiforov"
float64 threshold          # decision threshold B of the method's statistic
string[] names             # sensor names
float64[] llr              # per-sensor test statistic (LLR of the Modified / Advanced SPRT)
float64[] parity           # raw parity p = V m (rad/s); 0 for isolated sensors
float64[] modified_parity  # parity with misalignment, scale factor and bias removed (rad/s)
float64[] controlled_parity # controlled parity p* that drives the test (rad/s)
bool[] active              # false once isolated
bool[] present             # the sensor's sample entered this epoch

# Accelerometers (issue 10): the accelerometers' Monitor in the same epoch, the same
# fields for the specific force (m/s^2); arrays in the order of accel_names. Without
# accelerometers (accel_names empty): accel_mode "" and empty arrays.
string accel_mode                # the accelerometers' mode (their capability may differ from the gyros')
float64 accel_threshold          # their threshold B
string[] accel_names             # accelerometer names (parameter accel_names)
float64[] accel_llr              # per-accelerometer test statistic (held while no fused gyro rate exists)
float64[] accel_parity           # raw parity of the lever-arm-compensated specific forces (m/s^2)
float64[] accel_modified_parity  # with misalignment, scale factor and bias removed (m/s^2)
float64[] accel_controlled_parity # controlled parity (m/s^2)
bool[] accel_active              # false once isolated
bool[] accel_present             # the accelerometer's sample entered this epoch
