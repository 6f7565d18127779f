"""Test-wide settings: DDS on loopback only, one ROS_DOMAIN_ID per test run."""
import os

from redundant_imu_fdi import dds_loopback  # before rclpy loads

dds_loopback.apply(os.environ)
