# Source me: `. ./env.sh` — the venv, the workspace overlay and loopback-only DDS.
# Works from bash and zsh; safe to source twice.
# Through a symlink too: the real directory of this file.
_auv_root=$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]:-$0}")")" && pwd -P)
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
# The workspace's executables (what `ros2 run <pkg> <exe>` starts) on PATH: `launch_graph`,
# `analyze`, `replay`, `plant`, ... (once, however often this file is sourced).
for _auv_pkg in "$_auv_root"/install/*/; do
  _auv_bin="${_auv_pkg}lib/$(basename "$_auv_pkg")"
  case ":$PATH:" in *":$_auv_bin:"*) ;; *) [ -d "$_auv_bin" ] && PATH="$_auv_bin:$PATH" ;; esac
done
unset _auv_pkg
unset _auv_bin
export PATH
# DDS stays on this machine unless the user chose otherwise.
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
export AUV_ROOT="$_auv_root"
# Compiled numba kernels of the libraries (filled by `make setup`, git-ignored). Always the
# workspace's own, whatever the caller's environment names: setup fills it and empties it
# when it rebuilds, and must neither miss it nor empty a cache shared with other projects.
export NUMBA_CACHE_DIR="$_auv_root/.numba_cache"
unset _auv_root
