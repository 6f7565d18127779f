"""
Fault detection and isolation for redundant single-axis gyros.

The algorithm lives in :mod:`redundant_imu_fdi.core` (numpy only, no ROS); the
simulator in :mod:`redundant_imu_fdi.sim`; the ROS 2 node, bag tools and command
line are thin layers over them.
"""


def __getattr__(name: str) -> str:
    """
    Return ``__version__``, the installed package's version, on first use.

    It is setup.py's version (package.xml's), read from the package metadata, so that it
    is written nowhere else.
    """
    if name != '__version__':
        raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version('redundant_imu_fdi')
    except PackageNotFoundError:  # a source tree that was never installed
        return '0+unknown'
