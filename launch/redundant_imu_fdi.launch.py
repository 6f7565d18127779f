"""Start the redundant_imu_fdi node with the package's parameter file.

    ros2 launch redundant_imu_fdi redundant_imu_fdi.launch.py [params_file:=/path/to.yaml]
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    default_params = os.path.join(
        get_package_share_directory("redundant_imu_fdi"), "config", "redundant_imu_fdi.yaml"
    )
    params_file = LaunchConfiguration("params_file")
    return LaunchDescription([
        DeclareLaunchArgument("params_file", default_value=default_params,
                              description="ROS 2 parameter file of the node"),
        Node(
            package="redundant_imu_fdi",
            executable="fdi_node",
            name="redundant_imu_fdi",
            parameters=[params_file],
            output="screen",
        ),
    ])
