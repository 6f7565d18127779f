"""
The loopback-only DDS environment of ``make test``, ``make demo`` and ``make bench``.

Ground rule: DDS traffic stays on 127.0.0.1. The Fast DDS profile (PROFILE) binds every
socket there; the variables below are forced because each one makes rmw_fastrtps or Fast
DDS add transports or peers past the profile (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
opened sockets on 0.0.0.0 and the external interface in a trial; test_layout checks the
sockets of a running node). No ROS import: it runs before rclpy loads.
"""
from __future__ import annotations

import os
from pathlib import Path
import sys
from typing import MutableMapping

ROOT = Path(__file__).resolve().parents[1]
PROFILE = ROOT / 'config' / 'fastdds_loopback.xml'

#: Set whatever the caller's environment says.
FORCED = {
    'FASTRTPS_DEFAULT_PROFILES_FILE': str(PROFILE),
    'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp',  # the profile is Fast DDS's
    'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SYSTEM_DEFAULT',  # = the profile decides
}
#: Removed: each adds peers, servers or transports of its own.
REMOVED = (
    'ROS_LOCALHOST_ONLY',
    'ROS_STATIC_PEERS',
    'ROS_DISCOVERY_SERVER',
    'ROS_SUPER_CLIENT',
    'FASTDDS_BUILTIN_TRANSPORTS',
    'FASTDDS_DEFAULT_PROFILES_FILE',
    'FASTDDS_ENVIRONMENT_FILE',
)


def apply(environ: MutableMapping[str, str] = os.environ) -> MutableMapping[str, str]:
    """
    Make ``environ`` loopback-only.

    Keep its ROS_DOMAIN_ID, ROS_LOG_DIR and AMENT_PREFIX_PATH if set (else: a domain per process,
    the repository's log dir, this interpreter's prefix). Returns ``environ``.
    """
    environ.update(FORCED)
    for name in REMOVED:
        environ.pop(name, None)
    environ.setdefault('ROS_DOMAIN_ID', str(100 + os.getpid() % 100))
    environ.setdefault('ROS_LOG_DIR', str(ROOT / '.ros_log'))
    environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    return environ


def shell_lines(environ: MutableMapping[str, str] = os.environ) -> str:
    """
    Return the bash lines that give a shell what :func:`apply` gives ``environ``.

    ``scripts/env.sh`` evaluates them (for a user's shell and for every make target), so the
    variables are written here only. AMENT_PREFIX_PATH is this interpreter's prefix (the venv).
    """
    import shlex

    env = apply(dict(environ))
    env['AMENT_PREFIX_PATH'] = sys.prefix  # the venv's ROS packages, as make sets it
    names = (*FORCED, 'ROS_DOMAIN_ID', 'ROS_LOG_DIR', 'AMENT_PREFIX_PATH')
    lines = [f'export {n}={shlex.quote(env[n])}' for n in names]
    lines.append('unset ' + ' '.join(REMOVED))
    return '\n'.join(lines) + '\n'


if __name__ == '__main__':
    sys.stdout.write(shell_lines())
