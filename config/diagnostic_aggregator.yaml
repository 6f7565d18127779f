# diagnostic_aggregator analyzers for redundant_imu_fdi: groups the node's /diagnostics
# statuses under "Redundant IMU FDI" on /diagnostics_agg (rqt_robot_monitor, Foxglove).
#   ros2 run diagnostic_aggregator aggregator_node --ros-args --params-file \
#     $(ros2 pkg prefix redundant_imu_fdi)/share/redundant_imu_fdi/config/diagnostic_aggregator.yaml
# The node names its statuses "<node name>: <sensor>", "<node name>: gyro set" and, per
# device, "<node name>: device <name>" (ros/diagnostics.py); with accelerometers also
# "<node name>: <accelerometer>" and "<node name>: accel set". The matchers below are for
# the default node name (redundant_imu_fdi) and sensor names (gyro_1 ... gyro_6); a
# renamed node or other sensor names need the prefixes edited. Every status of the node
# is matched by exactly one analyzer (test/test_dashboards.py checks it on a replay).
analyzers:
  ros__parameters:
    path: Aggregation
    redundant_imu_fdi:
      type: diagnostic_aggregator/AnalyzerGroup
      path: Redundant IMU FDI
      analyzers:
        gyro_set:
          type: diagnostic_aggregator/GenericAnalyzer
          path: Gyro set
          # expected: shown (as missing) when the node publishes nothing
          expected: [ 'redundant_imu_fdi: gyro set' ]
          remove_prefix: [ 'redundant_imu_fdi: ' ]
        gyros:
          type: diagnostic_aggregator/GenericAnalyzer
          path: Gyros
          startswith: [ 'redundant_imu_fdi: gyro_' ]
          remove_prefix: [ 'redundant_imu_fdi: ' ]
        devices:
          type: diagnostic_aggregator/GenericAnalyzer
          path: Devices
          startswith: [ 'redundant_imu_fdi: device ' ]
          remove_prefix: [ 'redundant_imu_fdi: device ' ]
        # with accelerometers (accel_names, issue 10): their set; their channels are
        # named by accel_names (no default): add an analyzer for them, e.g. for the
        # import's names imu1_ax ...: regex: [ 'redundant_imu_fdi: imu[0-9]+_a[xyz]' ]
        accel_set:
          type: diagnostic_aggregator/GenericAnalyzer
          path: Accelerometer set
          name: [ 'redundant_imu_fdi: accel set' ]
          remove_prefix: [ 'redundant_imu_fdi: ' ]
