"""Test-wide settings: DDS on loopback only, one ROS_DOMAIN_ID per test run, and the
caches a run keeps (threshold roots, redundant_imu_fdi/threshold_cache.py) in a directory
of this test run, not the user's."""
import os
import tempfile

from redundant_imu_fdi import dds_loopback  # before rclpy loads

dds_loopback.apply(os.environ)
os.environ["XDG_CACHE_HOME"] = tempfile.mkdtemp(prefix="redundant_imu_fdi_test_cache_")
