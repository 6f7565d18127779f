# Parameters of the redundant_imu_fdi node (every value here is the default).
# Generated from redundant_imu_fdi/params_spec.py by `make params`: edit the spec, not
# this file.
#   fdi_node --ros-args --params-file config/redundant_imu_fdi.yaml
# Units are SI: rad/s, s, Hz. "(1|m)": one value for all sensors or one per sensor;
# "(m)": one per sensor; "(3m)": three per sensor, row by row. "(live)": may be changed
# at runtime (ros2 param set), applied at once; "(read-only)": fixed at start. The others
# are structural: refused while active, staged while unconfigured or inactive and
# applied at the next configure.
/**:
  ros__parameters:
    # --- the gyros ------------------------------------------------------------------------
    # One name per gyro; the order is the sensor index of every output array. Their number
    # is m (at least 4); without it, m = len(sensor_axes) / 3, and the names are gyro_1 ..
    # gyro_m.
    sensor_names: [gyro_1, gyro_2, gyro_3, gyro_4, gyro_5, gyro_6]
    # (m) Input topic per gyro; channels of one IMU share its topic. Without it,
    # /gyros/<name> for each name. Channels that share a topic are one device (IMU).
    sensor_topics: [/gyros/gyro_1, /gyros/gyro_2, /gyros/gyro_3, /gyros/gyro_4, /gyros/gyro_5, /gyros/gyro_6]
    # (1|m) Message type per topic: imu (sensor_msgs/Imu, angular_velocity.<field>),
    # vector3_stamped (geometry_msgs/Vector3Stamped, vector.<field>) or float64
    # (std_msgs/Float64, stamped on arrival: the weakest, transport jitter enters).
    sensor_types: [imu]
    # (1|m) Component carrying the gyro's rate (two 3-axis IMUs = six channels). One of: x,
    # y, z. Quote y in a list: a bare y is a bool to ROS ('x', 'y', 'z').
    sensor_fields: [x]
    # (3m) Body-frame unit sensitive axis of each gyro, row by row. The default is the
    # dodecahedron of Kim, Yang, Shim (ICCAS 2003), Fig. 3, for 6 gyros; other m need their
    # axes. Rank 3, at least 4 rows.
    sensor_axes: [0.6071, 0.0, 0.7947,
                  -0.3035, 0.5257, 0.7947,
                  -0.3035, -0.5257, 0.7947,
                  -0.9822, 0.0, 0.1876,
                  0.4911, -0.8507, 0.1876,
                  0.4911, 0.8507, 0.1876]
    # (1|m) White noise std per sample; 0 = estimated from data during calibration [rad/s].
    # Must be >= 0 rad/s. A configured value is checked against the data (off by > 2x: a
    # WARN) and the test never runs below what the data show. The paper's tactical gyros:
    # 4.8481e-6 rad/s = 1 deg/h.
    noise_std: [0.0]
    # (1|m) Quantization step (per LSB), floor of the noise estimate; 0 = unknown [rad/s].
    # Must be >= 0 rad/s.
    quantization: [0.0]
    # Misalignment std of the error budget in the covariance of ~/fused_imu [rad]. Must be
    # >= 0 rad. The sensor error budget (the paper's Table 1): the part of these errors in
    # the rate space is not observable from parity and stays in the fused rate. 0 for all
    # three = noise-only covariance.
    misalignment_std: 5.0e-04
    # Scale-factor std of the error budget (5e-6 = 5 ppm). Must be >= 0.
    scale_factor_std: 5.0e-06
    # Bias std of the error budget (4.8481e-6 rad/s = 1 deg/h) [rad/s]. Must be >= 0 rad/s.
    bias_std: 4.8481e-06
    # Nominal sample rate of every gyro [Hz]. Must be in [1, 10000] Hz.
    sample_rate: 50.0
    # Input QoS: sensor_data (best effort, keep last 100, volatile; also receives from
    # reliable publishers) or reliable (keep last 1000; for bag replay faster than real
    # time).
    input_qos: sensor_data
    # Raw-CDR inputs on an input thread of their own and template serializers
    # (ros/fast_io.py); false = plain rclpy subscriptions and messages, same outputs
    # (read-only).
    fast_io: true
    # The gyro and accelerometer Monitors' common epoch compiled (numba,
    # redundant_imu_fdi/fast) where it covers the method; false = the pure-Python core (the
    # reference), same results to 1e-12 (read-only).
    compiled: true
    # One name per device (topic), in order of first appearance; [] = the topics. A
    # parameter file cannot hold the empty default (an empty list has no type in rcl), so it
    # is commented out.
    # device_names: [imu_a, imu_b]
    # What an isolation takes out: the whole device (IMU) or the channel.
    isolation_scope: device

    # --- the accelerometers ---------------------------------------------------------------
    # One name per accelerometer ([] = gyros only); the order is the accelerometer index of
    # the accel_* outputs. Their number is n (none, or at least 4); names are unique over
    # gyros and accelerometers. An accelerometer on a gyro's Imu topic is read from the same
    # message (linear_acceleration.<field>) and is that gyro's device: the device logic
    # (isolation scope, clock) applies to both. A parameter file cannot hold an empty list:
    # the names, topics, axes and positions are commented out.
    # accel_names: [imu1_ax, imu1_ay, imu1_az, imu2_ax, imu2_ay, imu2_az, ...]
    # (n) Input topic per accelerometer (a gyro's Imu topic: the same subscription). Without
    # it, /accels/<name> for each name.
    # accel_topics: [/imu_1/data, /imu_1/data, /imu_1/data, ...]
    # (1|n) Message type per accelerometer topic: imu (sensor_msgs/Imu,
    # linear_acceleration.<field>) or vector3_stamped (geometry_msgs/Vector3Stamped,
    # vector.<field>; not a gyro's topic: its one vector is the rate).
    accel_types: [imu]
    # (1|n) Component carrying the accelerometer's specific force. One of: x, y, z. Quote y
    # in a list: a bare y is a bool to ROS ('x', 'y', 'z').
    accel_fields: [x]
    # (3n) Body-frame unit sensitive axis of each accelerometer, row by row; required with
    # accelerometers. Rank 3, unit rows (within 1e-3).
    # accel_axes: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, ...]
    # (3n) Where each accelerometer sits (body frame), row by row; required with
    # accelerometers [m]. Must be in [-100, 100] m. The lever arms: f_k = f_0 + w_dot x r_k
    # + w x (w x r_k) is compensated with the fused gyro rate.
    # accel_positions: [0.0065, 0.0065, 0.0, 0.0065, 0.0065, 0.0, ...]
    # (1|n) Accelerometer white noise std per sample; 0 = estimated from data during
    # calibration [m/s^2]. Must be >= 0 m/s^2.
    accel_noise_std: [0.0]
    # (1|n) Accelerometer quantization step (per LSB), floor of the noise estimate; 0 =
    # unknown [m/s^2]. Must be >= 0 m/s^2.
    accel_quantization: [0.0]
    # |specific force| >= this is rejected as saturated; 0 = off [m/s^2]. Must be >= 0
    # m/s^2.
    accel_saturation_limit: 0.0
    # Accelerometers' bias std of the fused specific force's error budget (1 mg) [m/s^2].
    # Must be >= 0 m/s^2.
    accel_bias_std: 0.0098
    # Accelerometers' two-stage KF: prior std of the misalignment / scale-factor entries.
    # Must be > 0.
    accel_kf_x_std: 0.005
    # Accelerometers' two-stage KF: prior bias std (consumer MEMS zero-g offsets are up to
    # 80-150 mg); its random walk is 0 [m/s^2]. Must be > 0 m/s^2.
    accel_kf_bias_std: 1.5
    # Accelerometers, methods advanced / modified: block_time's low-frequency test on the
    # accelerometers' Monitor (block means of the parity, their spread measured in
    # calibration, the false-alarm budget in halves), set apart from the gyros' because
    # their vibration differs; 0 = off [s]. Must be in [0, 60] s. With accelerometers, 0 or
    # at least two periods. In flight the accelerometers' per-sample spread is vibration of
    # 1.5-4 m/s^2 whose 0.5 s means have a std of at most 0.1-0.32 m/s^2: a bias of a few
    # m/s^2 is below the per-sample test's reach and many block stds. 0.5 s: no healthy IMU
    # isolated on the 27 quadrotor flights nor on the MIMU4444 array, and 5 m/s^2 on one
    # axis within 2.02 s on 25 of the flights (docs/results.md "The accelerometers in
    # flight"). Its block noise is measured in calibration; after the gyros' calibration at
    # rest the test runs on it while the body's rotation stays as calibration's (a calm
    # hover), and from the first turn beyond it holds no evidence and measures its block
    # noise again over as many blocks (an unconfigured lever arm's term is then in it). Off
    # by default (a fault in that window waits for its end). A calibration shorter than 4
    # blocks or a stored calibration leaves it off.
    accel_block_time: 0.0
    # Method px4, accelerometers: inconsistency threshold (EKF2_SEL_IMU_ACC) [m/s^2]. Must
    # be > 0 m/s^2.
    accel_px4_rate_threshold: 1.0
    # Method px4, accelerometers: accumulated inconsistency threshold (EKF2_SEL_IMU_VEL)
    # [m/s]. Must be > 0 m/s.
    accel_px4_angle_threshold: 0.5

    # --- outputs --------------------------------------------------------------------------
    # The frame_id of ~/fused_imu and ~/health (live).
    body_frame_id: base_link
    # Publish ~/health every N epochs (live). Must be >= 1. At least one ~/health per
    # minute: N <= 60 x sample_rate.
    health_decimation: 1
    # Period of /diagnostics; also published at once on an isolation or a mode change [s]
    # (live). Must be in [0.05, 60] s.
    diagnostics_period: 1.0
    # Node-clock time without a message before a gyro's diagnostics go STALE [s] (live).
    # Must be in [0.1, 60] s.
    stale_timeout: 1.0
    # Diagnostics WARN when a gyro's statistic exceeds this fraction of the threshold
    # (live). Must be in (0, 1).
    warn_fraction: 0.5

    # --- detection ------------------------------------------------------------------------
    # Detector: advanced (Advanced SPRT, controlled parity), modified (Modified SPRT), glt
    # (generalized likelihood test), px4 (PX4 EKF2 selector), nikiforov.
    method: advanced
    # Parity fed to the detector: modified (eq. 21, the two-stage KF removes misalignment,
    # scale factor and bias), compensated (eq. 20), none (raw parity).
    compensation: modified
    # CALIBRATING time (Kalman filter converging, no decisions) after start and ~/reset [s].
    # Must be in [0, 3600] s. 30 s: the two-stage filter needs motion and time to tell
    # misalignment from bias (over 10 s of smooth motion they are confounded and the
    # modified parity keeps a mean of up to 0.4 sigma; 30 s brings it under 0.1 sigma).
    # Calibrate while the vehicle moves: at rest the misalignment is not learned. 0 needs
    # every noise_std configured (> 0).
    calibration_time: 30.0
    # Design bias fault F in units of noise_std (sets the CUSUM drift a1 = F V_kk). Must be
    # in (0, 100]. Also at least what keeps the CUSUM from drifting up with no fault (a1 /
    # sigma_p > 1.596).
    design_fault_ratio: 6.0
    # Target mean time between false alarms of the whole set (9.4608e7 s = 3 years) [s].
    # Must be >= 1 s. And m x false_alarm_mtbf x sample_rate <= 1e13 samples: the run
    # lengths the threshold design resolves.
    false_alarm_mtbf: 9.4608e+07
    # Decision threshold B; 0 = designed from false_alarm_mtbf for each geometry (again
    # after every isolation). Must be >= 0.
    threshold: 0.0
    # Threshold design: arl (run length of the CUSUM actually run) or eq7 (the paper's eq.
    # 7).
    threshold_method: arl
    # Two-stage KF: correlation time of x (eq. 17) [s]. Must be > 0 s. The priors (kf_x_std,
    # kf_bias_std) fit consumer MEMS (mounting off by degrees, 1-3 % scale, biases of a few
    # deg/s) and cost tactical gyros nothing once the data have been seen; tau is long
    # enough that the wide prior's Markov drift stays below 0.1 sigma_p: (17) drifts x by
    # about x_std sqrt(2 t / tau), and 1e9 s let X wander by 1.2e-5 in 30 s (15 % of
    # sensitivity at 10 deg/s on tactical gyros). FdiConfig.paper() keeps the Table 1-sized
    # priors of core.kalman.KalmanConfig.
    kf_tau: 1.0e+12
    # Two-stage KF: prior std of the misalignment / scale-factor entries. Must be > 0.
    kf_x_std: 0.05
    # Two-stage KF: prior bias std (0.1 rad/s ~ 6 deg/s) [rad/s]. Must be > 0 rad/s.
    kf_bias_std: 0.1
    # Two-stage KF: bias random walk (eq. 18); 0 = constant bias [rad/s/sqrt(s)]. Must be >=
    # 0 rad/s/sqrt(s).
    kf_bias_walk: 0.0
    # Two-stage KF in calibration, and while it learns X after a calibration at rest: an
    # epoch whose innovation lies beyond its 1 - 1e-4 chi2 quantile is weighed as one at it
    # (at rest a heavy-tailed sample or a burst otherwise teaches X its own direction, and
    # the take-off isolates a healthy IMU; the learning robust too, else a jerk after a
    # calibration that down-weighed the first motion is taught to X at full gain); false =
    # the Gaussian update (the paper).
    kf_robust: false
    # After calibration: time constant of the tracking of X and b; 0 = frozen (the paper)
    # [s]. Must be >= 0 s.
    tracking_time: 60.0
    # Methods advanced / modified: the least time of evidence that carries a statistic from
    # 0 to B (one epoch adds at most B / (n - 1/8), n = evidence_time * sample_rate, the 1/8
    # keeping B off the values capped steps reach, and takes back at most a quarter of that;
    # a sample 20 sigma out adds at most B / 3 more, out of a credit that refills at B / n
    # per epoch): a burst of heavy-tailed samples shorter than it (a third of it if gross)
    # isolates nothing, and a fault costs at least that; 0 = unbounded (the paper) [s]. Must
    # be in [0, 60] s.
    evidence_time: 0.5
    # After calibration the sensitivity rises linearly from 0 to 1 over this time (the
    # estimates meet data they were not calibrated on: a calibration in flight ends without
    # a step, and the test never starts high); 0 = at once (the paper) [s]. Must be in [0,
    # 600] s.
    settle_time: 2.0
    # Gyros, methods advanced / modified: > 0 adds the low-frequency test beside the
    # per-sample one: a CUSUM per sensor on the parity's means over blocks of this time,
    # scaled by their spread measured in calibration (a small bias under a vibration that is
    # mostly high-frequency; after a calibration at rest the test waits and measures that
    # spread again over as many blocks in motion); the false-alarm budget is split in halves
    # between the two tests; at least 4 blocks of evidence carry it to B; 0 = off (the
    # paper). 0.5 s (the default): a 10 deg/s bias isolated within 5 s in 5 of 7 development
    # flight runs and 21 of 37 held out (0: 2 and 10), no healthy isolation on the 27
    # flights (docs/results.md, the issue 18 items); the accelerometers': accel_block_time
    # [s]. Must be in [0, 60] s. Under two sample periods (sample_rate below 4 Hz for 0.5 s)
    # the test is off, with a warning at configure naming block_time and sample_rate.
    block_time: 0.5
    # Gyros and accelerometers, with a low-frequency test, opt-in: while its block noise is
    # measured again in motion (the window after a calibration at rest or an isolation) the
    # test already decides, each block weighed against the window's blocks before every run
    # of evidence under way (their upper-bounded spread, never below calibration's); false =
    # it holds until the window's end (with it the window's epochs run in the core Monitor,
    # not the compiled one).
    block_window_trial: false
    # The motion-aware variance model (lowers sensitivity in violent motion, not at rest).
    motion_model: true
    # Gyros: > 0 makes the motion-aware variance the mean over this time of its one-epoch
    # unbiased estimate, per group of parity components (co-aligned IMUs: per axis), instead
    # of the envelope of one estimate for all (which runs several times above what the
    # healthy parity shows in rough flight); runs in the core Monitor, not the compiled one;
    # 0 = the envelope [s]. Must be in [0, 60] s.
    motion_average_time: 0.0
    # Gyros: learn each sensor's apparent delay on the angular acceleration (own clocks,
    # filters) and remove it from the parity before the test; the motion-aware variance then
    # charges only what it leaves (runs in the core Monitor, not the compiled one).
    lag_model: false
    # Gyros, after a calibration at rest: > 0 makes the KF that then learns the misalignment
    # in motion weigh each epoch's lag budget (the motion-aware variance's 2 ms times the
    # angular acceleration) as an error correlated over this time, so that unsynchronised
    # IMUs at a take-off do not teach it their lag as misalignment; it learns over longer
    # motion instead; 0 = the noise alone (the epochs it steps on run in the core Monitor
    # either way) [s]. Must be in [0, 60] s.
    learn_lag_time: 0.0
    # Gyros, after a calibration that left the misalignment unseen (at rest): the KF that
    # then learns it in motion also learns each sensor's clock lag (own clocks, filters; its
    # regressor the angular acceleration, a prior std of 20 ms), so that it does not take
    # the lag for misalignment at a take-off (the epochs it steps on run in the core
    # Monitor).
    learn_lag: false
    # Gyros, after a calibration at rest: the KF that then learns the misalignment in motion
    # drops an epoch waiting for it when some statistic rose by one capped SPRT step since
    # that epoch, not while one stands over that level; an X error it took (a take-off jerk)
    # then no longer holds a statistic up and shuts out the turns that would correct it (the
    # epochs it steps on run in the core Monitor).
    learn_rise: false
    # Gyros, after a stored calibration is loaded: the noise is measured again over the
    # first calibration_time s of monitoring (deviations from a 0.125 s running mean, the
    # quieter half by angular acceleration) and the test runs on the larger of the stored
    # noise and that estimate raised to its upper confidence bound (3 standard errors) for
    # the epochs counted, from the end on the larger of the stored noise and the estimate; a
    # vehicle's vibration changes from flight to flight (those epochs run in the core
    # Monitor); false = the stored noise stands.
    remeasure_noise: true
    # Gyros, after a calibration at rest: the KF that then learns the misalignment in motion
    # adds to its R the model error its innovations show beyond its own covariance (their
    # mean square over its last 32 steps less H P H^T + R: covariance matching), so that a
    # first motion whose parity holds more than X w (lags, skew, vibration) does not leave
    # it surer of X than it is (the epochs it steps on run in the core Monitor).
    learn_model_error: false
    # An alarm on another device this soon after an isolation is a cascade: one
    # "inconsistent" event, nothing isolated (unless a quiet window shows the parity one
    # device's fault: a second fault, isolated) [s]. Must be >= 0 s.
    cascade_window: 1.0
    # Method px4: inconsistency rate threshold (7 deg/s, EKF2_SEL_IMU_RAT) [rad/s]. Must be
    # > 0 rad/s.
    px4_rate_threshold: 0.12217304763960307
    # Method px4: accumulated inconsistency threshold (15 deg, EKF2_SEL_IMU_ANG) [rad]. Must
    # be > 0 rad.
    px4_angle_threshold: 0.2617993877991494
    # Method glt: consecutive alarms before isolating. Must be >= 1.
    glt_persistence: 3

    # --- bad data and time ----------------------------------------------------------------
    # Stamp time without a valid sample from a gyro -> isolated (reason timeout) [s]. Must
    # be in (0, 10] s. And at least two periods (2 / sample_rate).
    sensor_timeout: 0.5
    # Consecutive invalid (non-finite, saturated) samples -> isolated (reason invalid_data).
    # Must be >= 1.
    max_consecutive_invalid: 25
    # |rate| >= this is rejected as saturated; 0 = off [rad/s]. Must be >= 0 rad/s.
    saturation_limit: 0.0
    # Stamps within this fraction of the period belong to the same sample-set. Must be in
    # (0, 1).
    sync_tolerance: 0.5
    # Stamp time to wait for a late gyro before emitting an incomplete sample-set; also the
    # sync window of clock faults (how far off the other gyros) [s]. Must be in [0, 1] s.
    # And at most sensor_timeout.
    sync_wait: 0.1
    # Most gyros this far back at once resets the assembly (bag loop, sim clock reset) with
    # a warning and no isolation [s]. Must be in (0, 60] s. And at least max(sync_wait, two
    # periods).
    time_jump_threshold: 1.0

    # --- persistence and start-up ---------------------------------------------------------
    # JSON-lines log of every isolation event, written before the event is published
    # (fsynced right after, off the data path); "" = off. "~" is the user's home.
    event_log: ~/.ros/redundant_imu_fdi/events.jsonl
    # Re-isolate at configure the gyros logged as isolated since the last ~/reset.
    persist_isolations: false
    # Stored calibration, written at each end of calibration and read at configure; "" =
    # off. Noise, misalignment, scale, bias and motion model, written atomically. When it
    # matches (sensor names, axes, sample_rate) the node monitors from its first sample; a
    # corrupt, mismatching or stale file gives a WARN and a fresh calibration.
    calibration_file: ~/.ros/redundant_imu_fdi/calibration.yaml
    # Wall-clock age after which a stored calibration is stale (2.592e6 s = 30 days); 0 =
    # never [s]. Must be >= 0 s.
    calibration_max_age: 2.592e+06
    # Configure and activate at start (false: wait for lifecycle transitions) (read-only).
    autostart: true
