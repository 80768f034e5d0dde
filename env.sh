# Source me: `. ./env.sh` — the venv, the workspace overlay and loopback-only DDS.
# Works from bash and zsh; safe to source twice.
_auv_root=$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")" && pwd)
if [ -f "$_auv_root/.venv/bin/activate" ]; then
  # shellcheck disable=SC1091
  . "$_auv_root/.venv/bin/activate"
fi
if [ -f "$_auv_root/install/setup.bash" ] && [ -n "${BASH_VERSION:-}" ]; then
  # shellcheck disable=SC1091
  . "$_auv_root/install/setup.bash"
elif [ -f "$_auv_root/install/setup.sh" ]; then
  COLCON_CURRENT_PREFIX="$_auv_root/install" . "$_auv_root/install/setup.sh"
fi
# DDS stays on this machine unless the user chose otherwise.
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
export AUV_ROOT="$_auv_root"
unset _auv_root
