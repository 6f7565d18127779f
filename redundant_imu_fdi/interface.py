"""
The node's name and its output table, in one place (no ROS here).

The node (ros/fdi_node.py), ``replay`` (fdi.mcap), the demo, the benchmarks and the
diagnostics prefix all read the names below, so a rename is one edit. Output topics are
relative to the node (``~/name``); :func:`output_topics` gives their full names under a
node name (``/redundant_imu_fdi/fused_imu``).
"""
from __future__ import annotations

#: The node's default name (``ros2 run``, the launch file, parameter files' top key).
NODE_NAME = 'redundant_imu_fdi'
#: The absolute topic that every diagnostic array goes to.
DIAGNOSTICS_TOPIC = '/diagnostics'
DIAGNOSTICS_TYPE = 'diagnostic_msgs/msg/DiagnosticArray'

#: ~/ name -> message type: the outputs of every configuration.
OUTPUTS = {
    'fused_imu': 'sensor_msgs/msg/Imu',
    'health': 'redundant_imu_fdi_msgs/msg/FdiHealth',
    'isolation_events': 'redundant_imu_fdi_msgs/msg/IsolationEvent',
    'calibration': 'redundant_imu_fdi_msgs/msg/FdiCalibration',
}
#: ~/ name -> message type: the accelerometers' Monitor (configured accelerometers only).
ACCEL_OUTPUTS = {
    'accel_health': 'redundant_imu_fdi_msgs/msg/FdiHealth',
    'accel_calibration': 'redundant_imu_fdi_msgs/msg/FdiCalibration',
}


def node_namespace(node_name: str = NODE_NAME) -> str:
    """Return the absolute prefix of the node's private topics: ``/`` + the node name."""
    return '/' + node_name.strip('/')


def output_topic(name: str, node_name: str = NODE_NAME) -> str:
    """Return the full name of the output ``~/name``."""
    return f'{node_namespace(node_name)}/{name}'


def output_topics(accel: bool = False, node_name: str = NODE_NAME,
                  diagnostics: bool = True) -> dict[str, str]:
    """
    Return full topic name -> message type of what the node publishes.

    In the order fused, health, diagnostics, events, calibration (the accelerometers' two after
    them with ``accel``).
    """
    out = {output_topic('fused_imu', node_name): OUTPUTS['fused_imu'],
           output_topic('health', node_name): OUTPUTS['health']}
    if diagnostics:
        out[DIAGNOSTICS_TOPIC] = DIAGNOSTICS_TYPE
    out[output_topic('isolation_events', node_name)] = OUTPUTS['isolation_events']
    out[output_topic('calibration', node_name)] = OUTPUTS['calibration']
    if accel:
        out.update({output_topic(k, node_name): v for k, v in ACCEL_OUTPUTS.items()})
    return out
