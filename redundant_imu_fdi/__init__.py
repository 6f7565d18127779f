"""Fault detection and isolation for redundant single-axis gyros.

The algorithm lives in :mod:`redundant_imu_fdi.core` (numpy only, no ROS); the
simulator in :mod:`redundant_imu_fdi.sim`; the ROS 2 node, bag tools and command
line are thin layers over them.
"""

__version__ = "0.1.0"
