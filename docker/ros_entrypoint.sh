#!/usr/bin/env bash
# docker/Dockerfile.ros entry point: apt ROS, the TTC-X venv and the built workspace, then CMD.
set -e
set +u
# shellcheck disable=SC1091
source /opt/ros/jazzy/setup.bash
# shellcheck disable=SC1091
source /opt/ttcx-venv/bin/activate
# shellcheck disable=SC1091
source /ttcx/ros_ws/install/setup.bash
set -u
export TTCX_ROOT=/ttcx TTCX_SYSTEM_ROS=1
exec "$@"
