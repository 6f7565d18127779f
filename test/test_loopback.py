"""
Ground rule: DDS traffic stays on 127.0.0.1.

Checked on the sockets of a running fdi_node and of this (subscribing) process, not only on the
profile's text.
"""
from __future__ import annotations

import ipaddress
import os

import psutil
from redundant_imu_fdi import dds_loopback
from ros_helpers import script, spin_until
from sensor_msgs.msg import Imu

NODE_NAME = 'test_node_loopback'


def _non_loopback(pid: int) -> list[str]:
    """Inet sockets of ``pid`` bound or connected to anything but 127.0.0.1."""
    bad = []
    for c in psutil.Process(pid).net_connections('inet'):
        for addr in (c.laddr, c.raddr):
            if addr and not ipaddress.ip_address(addr.ip).is_loopback:
                bad.append(f"{c.type.name} {c.laddr} -> {c.raddr or '-'}")
    return bad


def test_node_and_subscriber_sockets_are_loopback_only(ros_node, ros_processes):
    proc = ros_processes([script('fdi_node'), '--ros-args', '-r', f'__node:={NODE_NAME}'])
    topic = f'/{NODE_NAME}/fused_imu'
    ros_node.create_subscription(Imu, topic, lambda _: None, 10)
    # discovery both ways complete: every socket either side needs is open by then
    assert spin_until(ros_node, lambda: ros_node.count_publishers(topic) > 0, 30.0), proc.output()
    spin_until(ros_node, lambda: False, 1.0)  # a second of traffic either way
    assert proc.poll() is None, proc.output()
    node_pids = [proc.pid] + [p.pid for p in psutil.Process(proc.pid).children(recursive=True)]
    sockets = {pid: psutil.Process(pid).net_connections('inet') for pid in node_pids}
    assert any(
        sockets.values()
    ), 'the node opened no inet socket at all: checked the wrong process?'
    for pid in node_pids + [os.getpid()]:
        assert _non_loopback(pid) == [], f'pid {pid}'


def test_apply_overrides_what_would_leave_loopback():
    env = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'ROS_STATIC_PEERS': '192.0.2.7',
           'ROS_LOCALHOST_ONLY': '1', 'FASTRTPS_DEFAULT_PROFILES_FILE': '/elsewhere.xml',
           'ROS_DISCOVERY_SERVER': '192.0.2.9:11811', 'ROS_DOMAIN_ID': '42'}
    dds_loopback.apply(env)
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SYSTEM_DEFAULT'
    assert env['FASTRTPS_DEFAULT_PROFILES_FILE'] == str(dds_loopback.PROFILE)
    assert dds_loopback.PROFILE.is_file()
    for name in ('ROS_STATIC_PEERS', 'ROS_LOCALHOST_ONLY', 'ROS_DISCOVERY_SERVER'):
        assert name not in env
    assert env['ROS_DOMAIN_ID'] == '42'  # the caller's domain is kept
