"""Test-wide settings: DDS on loopback only, one ROS_DOMAIN_ID per test run."""
import os
import sys
from pathlib import Path

from redundant_imu_fdi import dds_loopback  # before rclpy loads

ROOT = Path(__file__).resolve().parents[1]
dds_loopback.apply(os.environ)
