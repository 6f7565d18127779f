"""ament_python package redundant_imu_fdi (colcon, or pip into a prefix with make setup)."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'redundant_imu_fdi'

setup(
    name=PACKAGE,
    # the same version as package.xml and msg_defs/package.xml (test_release checks;
    # catkin_prepare_release bumps all three); redundant_imu_fdi.__version__ reads it back
    version='0.2.0',
    packages=find_packages(include=[PACKAGE, f'{PACKAGE}.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (
            f'share/{PACKAGE}/config',
            glob('config/*.yaml') + glob('config/*.xml') + glob('config/*.json'),
        ),
        (f'share/{PACKAGE}/launch', glob('launch/*.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='redundant_imu_fdi maintainers',
    maintainer_email='maintainers@redundant-imu-fdi.invalid',
    description='Fault detection and isolation for redundant gyros (parity space, two-stage KF, '
                'Advanced SPRT)',
    license='Apache-2.0',
    python_requires='>=3.10',
    entry_points={
        'console_scripts': [
            'fdi_node = redundant_imu_fdi.ros.fdi_node:main',
            'relay_node = redundant_imu_fdi.ros.relay_node:main',
            'bag_play = redundant_imu_fdi.bag.player:main',
            'bag_record = redundant_imu_fdi.bag.recorder:main',
            'redundant-imu-fdi = redundant_imu_fdi.cli.main:main',
        ],
    },
)
