# Source this file (bash) to use the set-up environment: the venv, the ROS 2 wheels and
# the colcon install of hoigpt_msgs / hoigpt_ros.   source scripts/env.sh
_hoigpt_root="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")/.." && pwd)"
_hoigpt_venv="${HOIGPT_VENV:-$_hoigpt_root/.venv}"
export VIRTUAL_ENV="$_hoigpt_venv"
export PATH="$_hoigpt_venv/bin:$PATH"
export AMENT_PREFIX_PATH="$_hoigpt_venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export CMAKE_PREFIX_PATH="$_hoigpt_venv${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
export MUJOCO_GL="${MUJOCO_GL:-egl}"
if [ -f "$_hoigpt_root/install/setup.bash" ]; then
  # colcon's script chains the prefixes above; it expects COLCON_CURRENT_PREFIX unset.
  # shellcheck disable=SC1091
  . "$_hoigpt_root/install/setup.bash"
fi
# Import hoigpt_ros from the source tree (colcon's symlink build mirrors only the files
# present at build time).
export PYTHONPATH="$_hoigpt_root${PYTHONPATH:+:$PYTHONPATH}"
# Console scripts (hoigpt, the node executables) live in lib/<pkg> per ROS convention.
export PATH="$_hoigpt_root/install/hoigpt_ros/lib/hoigpt_ros:$PATH"
unset _hoigpt_root _hoigpt_venv
