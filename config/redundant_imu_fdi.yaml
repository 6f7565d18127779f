# Parameters of the redundant_imu_fdi node (every value here is the default).
#   fdi_node --ros-args --params-file config/redundant_imu_fdi.yaml
# Units are SI: rad/s, s, Hz. Parameters marked "(1|m)" take one value for all sensors
# or one per sensor. "live" = may be changed at runtime (ros2 param set) while active;
# the others are structural: refused while active, applied at the next activate /
# configure when set in the unconfigured or inactive state.
/**:
  ros__parameters:
    # --- the gyros (structural) -------------------------------------------------------
    # One name per sensor; the order is the sensor index in every output array.
    sensor_names: [gyro_1, gyro_2, gyro_3, gyro_4, gyro_5, gyro_6]
    # Input topic of each sensor.
    sensor_topics: [/gyros/gyro_1, /gyros/gyro_2, /gyros/gyro_3, /gyros/gyro_4, /gyros/gyro_5, /gyros/gyro_6]
    # (1|m) Message type per topic: imu (sensor_msgs/Imu, angular_velocity.<field>),
    # vector3_stamped (geometry_msgs/Vector3Stamped, vector.<field>) or float64
    # (std_msgs/Float64, stamped on arrival: the weakest option, transport jitter enters).
    sensor_types: [imu, imu, imu, imu, imu, imu]
    # (1|m) Component carrying the gyro's rate: x, y or z (two 3-axis IMUs = six channels).
    sensor_fields: [x, x, x, x, x, x]
    # Body-frame unit sensitive axis of each gyro, row by row (double[3m]); default: the
    # dodecahedron of Kim, Yang, Shim (ICCAS 2003), Fig. 3. Rank 3, at least 4 rows.
    sensor_axes: [ 0.6071,  0.0,    0.7947,
                  -0.3035,  0.5257, 0.7947,
                  -0.3035, -0.5257, 0.7947,
                  -0.9822,  0.0,    0.1876,
                   0.4911, -0.8507, 0.1876,
                   0.4911,  0.8507, 0.1876]
    # (1|m) White noise std per sample, rad/s (4.8481e-6 rad/s = 1 deg/h); 0 (the default)
    # = estimate each channel's noise from data during calibration. A configured value is
    # checked against the data (off by > 2x: a WARN) and the test never runs below what
    # the data show. (The paper's tactical gyros: 4.8481e-6 = 1 deg/h.)
    noise_std: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    # (1|m) Quantization, rad/s per LSB (0 = unknown): floor of the noise estimate.
    quantization: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    # Sensor error budget (the paper's Table 1), added to the covariance of ~/fused_imu:
    # the part of these errors in the rate space is not observable from parity and stays
    # in the fused rate. Misalignment std, rad (5e-4); scale-factor std (5 ppm); bias std,
    # rad/s (4.8481e-6 rad/s = 1 deg/h). 0 for all three = noise-only covariance.
    misalignment_std: 5.0e-4
    scale_factor_std: 5.0e-6
    bias_std: 4.8481e-6
    # Nominal sample rate of every gyro, Hz.
    sample_rate: 50.0
    # Input QoS: sensor_data (best effort, keep last 100, volatile; also receives from
    # reliable publishers) or reliable (keep last 1000; for bag replay faster than real time).
    input_qos: sensor_data
    # Devices: channels that share a topic are one device (IMU). device_names: one name
    # per device in order of first appearance ([] = the topics). isolation_scope: device
    # (an isolation takes the whole IMU out) or channel.
    # device_names: [imu_a, imu_b]
    isolation_scope: device
    # Accelerometers (issue 10): the other half of each IMU, through the same test on
    # lever-arm-compensated specific force. [] (the default) = gyros only. One entry per
    # channel: accel_types imu (linear_acceleration) | vector3_stamped, accel_fields
    # x | y | z, accel_axes double[3n] body-frame unit axes, accel_positions double[3n]
    # (m, body frame: where each sits), accel_noise_std m/s^2 (0 = estimate),
    # accel_quantization m/s^2 per LSB. An accelerometer on a gyro's topic is that
    # gyro's device (one IMU). Empty arrays cannot be written here (no type):
    # accel_names: [imu_a_ax, imu_a_ay, imu_a_az, imu_b_ax, imu_b_ay, imu_b_az]
    # accel_topics: [/imu_a/data, /imu_a/data, /imu_a/data, /imu_b/data, /imu_b/data, /imu_b/data]
    # accel_fields: ["x", "y", "z", "x", "y", "z"]
    # accel_axes: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, ...]
    # accel_positions: [0.05, 0.0, 0.0, 0.05, 0.0, 0.0, 0.05, 0.0, 0.0, ...]
    # m/s^2; |value| >= limit is rejected as saturated; 0 = off.
    accel_saturation_limit: 0.0

    # --- outputs ----------------------------------------------------------------------
    # frame_id of ~/fused_imu and ~/health (live).
    body_frame_id: base_link
    # Publish ~/health every N epochs (live).
    health_decimation: 1
    # Period of /diagnostics, s; it is also published at once on an isolation or a change
    # of mode (live).
    diagnostics_period: 1.0
    # Node-clock time without any message before a gyro's diagnostics go STALE, s (live).
    stale_timeout: 1.0
    # Diagnostics WARN when a gyro's statistic exceeds this fraction of the threshold (live).
    warn_fraction: 0.5

    # --- detection (structural unless marked live) ------------------------------------
    # Detector: advanced (Advanced SPRT, controlled parity), modified (Modified SPRT),
    # glt (generalized likelihood test), px4 (PX4 EKF2 selector), nikiforov.
    method: advanced
    # Parity fed to the detector: modified (eq. 21, two-stage KF removes misalignment,
    # scale factor and bias), compensated (eq. 20), none (raw parity).
    compensation: modified
    # s of CALIBRATING (Kalman filter converging, no decisions) after start and ~/reset.
    # 30 s: the two-stage filter needs motion and time to tell misalignment from bias
    # (over 10 s of smooth motion they are confounded and the modified parity keeps a
    # mean of up to 0.4 sigma, enough for false isolations over hours; 30 s brings it
    # under 0.1 sigma). Calibrate while the vehicle moves: at rest the misalignment is
    # not learned and its parity term comes back once the vehicle turns.
    calibration_time: 30.0
    # Design bias fault F in units of noise_std (sets the CUSUM drift a1 = F V_kk).
    design_fault_ratio: 6.0
    # Target mean time between false alarms of the whole set, s (9.4608e7 s = 3 years).
    false_alarm_mtbf: 9.4608e+7
    # Decision threshold B; 0 = designed from false_alarm_mtbf (for each geometry, i.e.
    # again after every isolation).
    threshold: 0.0
    # Threshold design: arl (run length of the CUSUM actually run) or eq7 (the paper's eq. 7).
    threshold_method: arl
    # Two-stage Kalman filter model, eqs. (17)-(19): correlation time of x, s; prior std of
    # the misalignment/scale-factor entries (dimensionless); prior bias std, rad/s
    # (0.1 rad/s ~ 6 deg/s); bias random walk, rad/s/sqrt(s) (0 = constant bias). The priors
    # fit consumer MEMS (mounting off by degrees, 1-3 % scale, biases of a few deg/s) and
    # cost tactical gyros nothing once the data have been seen; tau is long enough that
    # the wide prior's Markov drift stays below 0.1 sigma_p.
    kf_tau: 1.0e+12
    kf_x_std: 0.05
    kf_bias_std: 0.1
    kf_bias_walk: 0.0
    # After calibration: bias tracking time constant, s (0 = frozen, the paper); the
    # motion-aware variance model (lowers sensitivity in violent motion, not at rest);
    # an alarm on another device within cascade_window s of an isolation is a cascade:
    # one "inconsistent" event, nothing isolated.
    tracking_time: 60.0
    motion_model: true
    cascade_window: 1.0
    # PX4 selector (method px4): inconsistency rate 0.1222 rad/s (7 deg/s) and angle
    # 0.2618 rad (15 deg), as EKF2_SEL_IMU_RAT / EKF2_SEL_IMU_ANG.
    px4_rate_threshold: 0.1222
    px4_angle_threshold: 0.2618
    # method glt: consecutive alarms before isolating.
    glt_persistence: 3

    # --- bad data and time (structural) -----------------------------------------------
    # s of stamp time without a valid sample from a gyro -> isolated (reason timeout).
    sensor_timeout: 0.5
    # Consecutive invalid (non-finite, saturated) samples -> isolated (reason invalid_data).
    max_consecutive_invalid: 25
    # |rate| >= this is rejected as saturated, rad/s; 0 = off.
    saturation_limit: 0.0
    # Stamps within this fraction of the period belong to the same sample-set.
    sync_tolerance: 0.5
    # s of stamp time to wait for a late gyro before emitting an incomplete sample-set.
    sync_wait: 0.1
    # s; a stamp this far behind the newest resets the assembly (bag loop, sim clock
    # reset) with a warning and no isolation.
    time_jump_threshold: 1.0

    # --- persistence and start-up -----------------------------------------------------
    # JSON-lines log of every isolation event, fsynced before the event is published;
    # "" = off. "~" is the user's home.
    event_log: ~/.ros/redundant_imu_fdi/events.jsonl
    # Re-isolate at configure the gyros logged as isolated since the last ~/reset.
    persist_isolations: false
    # Stored calibration (noise, misalignment, scale, bias, motion model), written
    # atomically at the end of every calibration and read at configure: when it matches
    # (sensor names, axes, sample_rate) the node monitors from its first sample. A
    # corrupt, mismatching or stale file (older than calibration_max_age s of wall
    # clock; 0 = never stale) gives a WARN and a fresh calibration. "" = off.
    calibration_file: ~/.ros/redundant_imu_fdi/calibration.yaml
    calibration_max_age: 2.592e+6
    # Configure and activate at start (false: wait for lifecycle transitions).
    autostart: true
