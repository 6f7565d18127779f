"""Start the redundant_imu_fdi lifecycle node with the package's parameter file.

    ros2 launch redundant_imu_fdi redundant_imu_fdi.launch.py [params_file:=/path/to.yaml]
        [autostart:=true|false]

The node is a launch_ros LifecycleNode started unconfigured (its own ``autostart``
parameter false): with ``autostart:=true`` (default) this launch file takes it through
configure and activate with lifecycle events, as ros2/demos' lifecycle launch tests do;
with ``autostart:=false`` a lifecycle manager (or ``ros2 lifecycle set``) does. A failed
configure leaves the node unconfigured, with the reason on /diagnostics.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler
from launch.conditions import IfCondition
from launch.event_handlers import OnProcessStart
from launch.events import matches_action
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import LifecycleNode
from launch_ros.event_handlers import OnStateTransition
from launch_ros.events.lifecycle import ChangeState
from lifecycle_msgs.msg import Transition


def generate_launch_description():
    default_params = os.path.join(
        get_package_share_directory("redundant_imu_fdi"), "config", "redundant_imu_fdi.yaml"
    )
    params_file = LaunchConfiguration("params_file")
    autostart = LaunchConfiguration("autostart")
    node = LifecycleNode(
        package="redundant_imu_fdi",
        executable="fdi_node",
        name="redundant_imu_fdi",
        namespace="",
        # the node's own autostart off: the transitions below (or a manager) take it
        parameters=[params_file, {"autostart": False}],
        output="screen",
    )
    configure = RegisterEventHandler(OnProcessStart(target_action=node, on_start=[
        EmitEvent(event=ChangeState(lifecycle_node_matcher=matches_action(node),
                                    transition_id=Transition.TRANSITION_CONFIGURE)),
    ]), condition=IfCondition(autostart))
    activate = RegisterEventHandler(OnStateTransition(
        target_lifecycle_node=node, start_state="configuring", goal_state="inactive",
        entities=[EmitEvent(event=ChangeState(lifecycle_node_matcher=matches_action(node),
                                              transition_id=Transition.TRANSITION_ACTIVATE))],
    ), condition=IfCondition(autostart))
    return LaunchDescription([
        DeclareLaunchArgument("params_file", default_value=default_params,
                              description="ROS 2 parameter file of the node"),
        DeclareLaunchArgument("autostart", default_value="true",
                              description="configure and activate the node at start"),
        node,
        configure,
        activate,
    ])
