"""
rosbag2 tools on rosbags.

typestore, synthetic bags, fast reader (no rclpy here); player and recorder (rclpy) in bag.player /
bag.recorder.
"""
from redundant_imu_fdi.bag.reader import (
    bag_topics, BagError, read_info, read_samples, read_truth, Truth,
)
from redundant_imu_fdi.bag.synth import write_sim_bag
from redundant_imu_fdi.bag.typestore import BagFile, open_writer, typestore

__all__ = [
    'BagError',
    'BagFile',
    'Truth',
    'bag_topics',
    'open_writer',
    'read_info',
    'read_samples',
    'read_truth',
    'typestore',
    'write_sim_bag',
]
