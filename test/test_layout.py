"""The layout `ros2 run redundant_imu_fdi fdi_node` relies on, and the loopback profile."""
import os
from pathlib import Path
import xml.etree.ElementTree as ET

from ament_index_python.packages import get_package_prefix, get_package_share_directory


def test_package_in_ament_index_with_executable():
    prefix = Path(get_package_prefix('redundant_imu_fdi'))
    marker = prefix / 'share/ament_index/resource_index/packages/redundant_imu_fdi'
    assert marker.is_file()
    exe = prefix / 'lib' / 'redundant_imu_fdi' / 'fdi_node'
    assert exe.is_file() and os.access(exe, os.X_OK)
    share = Path(get_package_share_directory('redundant_imu_fdi'))
    assert (share / 'package.xml').is_file()
    for name in ('redundant_imu_fdi.yaml', 'foxglove_layout.json', 'plotjuggler_layout.xml',
                 'diagnostic_aggregator.yaml'):
        assert (share / 'config' / name).is_file(), name


def test_msgs_package_in_ament_index():
    assert Path(get_package_share_directory('redundant_imu_fdi_msgs'), 'msg').is_dir()
    from redundant_imu_fdi_msgs.msg import FdiHealth, IsolationEvent  # noqa: F401


def test_fastdds_profile_is_loopback_only():
    path = Path(os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'])
    ns = {'f': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}
    root = ET.parse(path).getroot()
    assert root.find('.//f:useBuiltinTransports', ns).text == 'false'
    addresses = [a.text for a in root.iterfind('.//f:address', ns)]
    assert addresses and set(addresses) == {'127.0.0.1'}
