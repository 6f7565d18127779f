# Parameters of redundant_imu_fdi for mimu4444_exp1_excerpt.mcap, imported from exp_1/data.bin, 0 to 95 s (mimu4444):
# 8 IMUs, 24 gyro channels; sensor_axes in the board frame
# (each IMU's mounting). Only what the recording gives: channels, topics, mounting,
# rate and saturation; every other parameter keeps its default.
#   redundant-imu-fdi replay mimu4444_exp1_excerpt.mcap --params mimu4444_exp1_excerpt.params.yaml
#   fdi_node --ros-args --params-file mimu4444_exp1_excerpt.params.yaml
/**:
  ros__parameters:
    sensor_names: [imu1_gx, imu1_gy, imu1_gz,
                   imu2_gx, imu2_gy, imu2_gz,
                   imu3_gx, imu3_gy, imu3_gz,
                   imu4_gx, imu4_gy, imu4_gz,
                   imu5_gx, imu5_gy, imu5_gz,
                   imu6_gx, imu6_gy, imu6_gz,
                   imu7_gx, imu7_gy, imu7_gz,
                   imu8_gx, imu8_gy, imu8_gz]
    sensor_topics: [/imu_1/data, /imu_1/data, /imu_1/data,
                    /imu_2/data, /imu_2/data, /imu_2/data,
                    /imu_3/data, /imu_3/data, /imu_3/data,
                    /imu_4/data, /imu_4/data, /imu_4/data,
                    /imu_5/data, /imu_5/data, /imu_5/data,
                    /imu_6/data, /imu_6/data, /imu_6/data,
                    /imu_7/data, /imu_7/data, /imu_7/data,
                    /imu_8/data, /imu_8/data, /imu_8/data]
    sensor_types: [imu]
    sensor_fields: [x, "y", z,
                    x, "y", z,
                    x, "y", z,
                    x, "y", z,
                    x, "y", z,
                    x, "y", z,
                    x, "y", z,
                    x, "y", z]
    sensor_axes: [1.0, 0.0, 0.0,   # imu1_gx
                  0.0, 1.0, 0.0,   # imu1_gy
                  0.0, 0.0, 1.0,   # imu1_gz
                  0.0, -1.0, 0.0,  # imu2_gx
                  -1.0, 0.0, 0.0,  # imu2_gy
                  0.0, 0.0, -1.0,  # imu2_gz
                  1.0, 0.0, 0.0,   # imu3_gx
                  0.0, 1.0, 0.0,   # imu3_gy
                  0.0, 0.0, 1.0,   # imu3_gz
                  0.0, -1.0, 0.0,  # imu4_gx
                  -1.0, 0.0, 0.0,  # imu4_gy
                  0.0, 0.0, -1.0,  # imu4_gz
                  1.0, 0.0, 0.0,   # imu5_gx
                  0.0, 1.0, 0.0,   # imu5_gy
                  0.0, 0.0, 1.0,   # imu5_gz
                  0.0, -1.0, 0.0,  # imu6_gx
                  -1.0, 0.0, 0.0,  # imu6_gy
                  0.0, 0.0, -1.0,  # imu6_gz
                  1.0, 0.0, 0.0,   # imu7_gx
                  0.0, 1.0, 0.0,   # imu7_gy
                  0.0, 0.0, 1.0,   # imu7_gz
                  0.0, -1.0, 0.0,  # imu8_gx
                  -1.0, 0.0, 0.0,  # imu8_gy
                  0.0, 0.0, -1.0]  # imu8_gz
    sample_rate: 62.5  # Hz, the measured median rate
    saturation_limit: 34.87093349723915  # rad/s: |rate| >= this is rejected as saturated
    quantization: 0.0010642251536550791  # rad/s per LSB
    device_names: [imu_1, imu_2, imu_3,
                   imu_4, imu_5, imu_6,
                   imu_7, imu_8]
    accel_names: [imu1_ax, imu1_ay, imu1_az,
                  imu2_ax, imu2_ay, imu2_az,
                  imu3_ax, imu3_ay, imu3_az,
                  imu4_ax, imu4_ay, imu4_az,
                  imu5_ax, imu5_ay, imu5_az,
                  imu6_ax, imu6_ay, imu6_az,
                  imu7_ax, imu7_ay, imu7_az,
                  imu8_ax, imu8_ay, imu8_az]
    accel_topics: [/imu_1/data, /imu_1/data, /imu_1/data,
                   /imu_2/data, /imu_2/data, /imu_2/data,
                   /imu_3/data, /imu_3/data, /imu_3/data,
                   /imu_4/data, /imu_4/data, /imu_4/data,
                   /imu_5/data, /imu_5/data, /imu_5/data,
                   /imu_6/data, /imu_6/data, /imu_6/data,
                   /imu_7/data, /imu_7/data, /imu_7/data,
                   /imu_8/data, /imu_8/data, /imu_8/data]
    accel_types: [imu]
    accel_fields: [x, "y", z,
                   x, "y", z,
                   x, "y", z,
                   x, "y", z,
                   x, "y", z,
                   x, "y", z,
                   x, "y", z,
                   x, "y", z]
    accel_axes: [1.0, 0.0, 0.0,   # imu1_ax
                 0.0, 1.0, 0.0,   # imu1_ay
                 0.0, 0.0, 1.0,   # imu1_az
                 0.0, -1.0, 0.0,  # imu2_ax
                 -1.0, 0.0, 0.0,  # imu2_ay
                 0.0, 0.0, -1.0,  # imu2_az
                 1.0, 0.0, 0.0,   # imu3_ax
                 0.0, 1.0, 0.0,   # imu3_ay
                 0.0, 0.0, 1.0,   # imu3_az
                 0.0, -1.0, 0.0,  # imu4_ax
                 -1.0, 0.0, 0.0,  # imu4_ay
                 0.0, 0.0, -1.0,  # imu4_az
                 1.0, 0.0, 0.0,   # imu5_ax
                 0.0, 1.0, 0.0,   # imu5_ay
                 0.0, 0.0, 1.0,   # imu5_az
                 0.0, -1.0, 0.0,  # imu6_ax
                 -1.0, 0.0, 0.0,  # imu6_ay
                 0.0, 0.0, -1.0,  # imu6_az
                 1.0, 0.0, 0.0,   # imu7_ax
                 0.0, 1.0, 0.0,   # imu7_ay
                 0.0, 0.0, 1.0,   # imu7_az
                 0.0, -1.0, 0.0,  # imu8_ax
                 -1.0, 0.0, 0.0,  # imu8_ay
                 0.0, 0.0, -1.0]  # imu8_az
    accel_positions: [-0.00945, 0.00945, 0.001,    # imu1_ax
                      -0.00945, 0.00945, 0.001,    # imu1_ay
                      -0.00945, 0.00945, 0.001,    # imu1_az
                      -0.00945, 0.00945, -0.001,   # imu2_ax
                      -0.00945, 0.00945, -0.001,   # imu2_ay
                      -0.00945, 0.00945, -0.001,   # imu2_az
                      -0.00945, -0.00945, 0.001,   # imu3_ax
                      -0.00945, -0.00945, 0.001,   # imu3_ay
                      -0.00945, -0.00945, 0.001,   # imu3_az
                      -0.00945, -0.00945, -0.001,  # imu4_ax
                      -0.00945, -0.00945, -0.001,  # imu4_ay
                      -0.00945, -0.00945, -0.001,  # imu4_az
                      0.00945, 0.00945, 0.001,     # imu5_ax
                      0.00945, 0.00945, 0.001,     # imu5_ay
                      0.00945, 0.00945, 0.001,     # imu5_az
                      0.00945, 0.00945, -0.001,    # imu6_ax
                      0.00945, 0.00945, -0.001,    # imu6_ay
                      0.00945, 0.00945, -0.001,    # imu6_az
                      0.00945, -0.00945, 0.001,    # imu7_ax
                      0.00945, -0.00945, 0.001,    # imu7_ay
                      0.00945, -0.00945, 0.001,    # imu7_az
                      0.00945, -0.00945, -0.001,   # imu8_ax
                      0.00945, -0.00945, -0.001,   # imu8_ay
                      0.00945, -0.00945, -0.001]   # imu8_az
    accel_saturation_limit: 156.89921739501952  # m/s^2: |specific force| >= this is rejected as saturated
    accel_quantization: 0.0047884033203125  # m/s^2 per LSB
    # Accelerometers: linear_acceleration of the same topics (m/s^2, IMU axes), 0.0047884 m/s^2 per LSB, saturated at 156.899 m/s^2.
    # IMU positions (m, board frame):
    #   imu_1: [-0.00945, 0.00945, 0.001]
    #   imu_2: [-0.00945, 0.00945, -0.001]
    #   imu_3: [-0.00945, -0.00945, 0.001]
    #   imu_4: [-0.00945, -0.00945, -0.001]
    #   imu_5: [0.00945, 0.00945, 0.001]
    #   imu_6: [0.00945, 0.00945, -0.001]
    #   imu_7: [0.00945, -0.00945, 0.001]
    #   imu_8: [0.00945, -0.00945, -0.001]
