# source env.sh -- a shell where the suite's nodes run (after `make setup`).
# Sets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST: no DDS traffic leaves this machine.
_bh_root=$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")" && pwd)
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
if [ -f /opt/ros/jazzy/setup.bash ]; then
  . /opt/ros/jazzy/setup.bash
fi
if [ -f "$_bh_root/.venv/bin/activate" ]; then
  . "$_bh_root/.venv/bin/activate"
fi
if [ -f "$_bh_root/install/setup.bash" ]; then
  . "$_bh_root/install/setup.bash"
else
  echo "env.sh: $_bh_root/install is missing; run 'make setup' first" >&2
fi
# The PyPI wheels install into the venv, which has no local_setup.* for setup.bash to
# chain: put it back on the ament index (README, "ROS 2 from PyPI").
if [ ! -d /opt/ros/jazzy ] && [ -d "$_bh_root/.venv/share/ament_index" ]; then
  case ":${AMENT_PREFIX_PATH:-}:" in
    *":$_bh_root/.venv:"*) ;;
    *) export AMENT_PREFIX_PATH="${AMENT_PREFIX_PATH:+$AMENT_PREFIX_PATH:}$_bh_root/.venv" ;;
  esac
fi
unset _bh_root
