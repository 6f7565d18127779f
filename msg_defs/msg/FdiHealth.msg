# Per-epoch state of redundant_imu_fdi. Arrays are sized by the number of sensors,
# in the order of sensor_names. ~/health: the gyros (rad/s); ~/accel_health (issue 10,
# only with accelerometers): the accelerometers' Monitor in the same epoch (same stamp),
# names = accel_names, parities in m/s^2.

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
