# Parameters of redundant_imu_fdi for bags/two_imus.mcap: the six dodecahedron gyros
# packed into two 3-axis sensor_msgs/Imu topics (angular_velocity x/y/z of each).
#   fdi_node --ros-args --params-file bags/two_imus.yaml
#   redundant-imu-fdi replay bags/two_imus.mcap --params bags/two_imus.yaml
# Every parameter not listed keeps its default (config/redundant_imu_fdi.yaml); the
# sensitive axes stay the dodecahedron's, in this channel order.
/**:
  ros__parameters:
    sensor_names: [gyro_1, gyro_2, gyro_3, gyro_4, gyro_5, gyro_6]
    sensor_topics: [/imu_a/data, /imu_a/data, /imu_a/data, /imu_b/data, /imu_b/data, /imu_b/data]
    sensor_types: [imu]
    # quoted: a bare y is a bool to ROS (rcl reads y / n / yes / no / on / off as bools),
    # and rcl refuses a list of mixed types
    sensor_fields: ['x', 'y', 'z', 'x', 'y', 'z']
