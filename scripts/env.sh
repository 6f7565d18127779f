# Source it (bash): `source scripts/env.sh`. The venv's tools (redundant-imu-fdi, fdi_node,
# bag_play, bag_record) on PATH and the ROS / DDS environment `make` uses: rmw_fastrtps_cpp
# with the loopback-only Fast DDS profile (config/fastdds_loopback.xml), the venv as the ROS
# prefix, the log directory .ros_log, and a ROS_DOMAIN_ID of its own unless one is set. The
# variables are those of redundant_imu_fdi/dds_loopback.py (written there only). Every make
# target sources this file too.
_fdi_root="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")/.." && pwd)"
if [ ! -x "$_fdi_root/.venv/bin/python" ]; then
    echo "scripts/env.sh: no $_fdi_root/.venv yet: run 'make setup' first" >&2
    unset _fdi_root
    return 1 2>/dev/null || exit 1
fi
export VIRTUAL_ENV="$_fdi_root/.venv"
case ":$PATH:" in
    *":$VIRTUAL_ENV/bin:"*) ;;
    *) export PATH="$VIRTUAL_ENV/bin:$PATH" ;;
esac
eval "$("$VIRTUAL_ENV/bin/python" "$_fdi_root/redundant_imu_fdi/dds_loopback.py")" || {
    echo "scripts/env.sh: $_fdi_root/redundant_imu_fdi/dds_loopback.py failed" >&2
    unset _fdi_root
    return 1 2>/dev/null || exit 1
}
unset _fdi_root
