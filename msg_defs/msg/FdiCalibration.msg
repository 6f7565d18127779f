# The calibration in force in redundant_imu_fdi: published on ~/calibration (reliable,
# transient local, depth 1: a late subscriber gets the last one) at the first monitored
# epoch after each end of calibration and after a stored calibration was loaded.
# Arrays are sized by the number of sensors, in the order of sensor_names. SI units.
# ~/calibration: the gyros (rad/s); ~/accel_calibration (issue 10, only with
# accelerometers): the accelerometers' (names = accel_names, noise in m/s^2, the motion
# coefficients in (m/s^2) per (m/s^2) and s), published with the gyros' (one stored
# calibration holds both).

std_msgs/Header header           # stamp: the epoch of publication (data time); frame_id = body_frame_id
string source                    # "calibrated" (learned from data in this run) or "loaded" (calibration_file)
string file                      # calibration_file written / read; "" = off or not stored
string digest                    # hash of the sensor names and axes (the file's key)
string[] names                   # sensor names
float64[] noise_estimate         # rad/s: white noise per sample estimated from data (NaN: not estimated)
float64[] noise_configured       # rad/s: the noise_std parameter (0 = estimate from data)
float64[] noise_std              # rad/s: the noise the test runs on
bool[] noise_warning             # the configured value is off the estimate by more than 2x
float64 motion_rate_coefficient  # c_w of the motion-aware variance model, rad/s per rad/s
float64 motion_acceleration_coefficient  # c_a of the model, s (rad/s per rad/s^2)
float64 sensitivity              # smallest scale of the test at publication (1 = full; < 1: unlearned misalignment or motion)
float64 threshold                # decision threshold B in force
