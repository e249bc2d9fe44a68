#!/usr/bin/env bash
# Container entry point: the ROS 2 Jazzy underlay, then the rbfntsm workspace, then
# the command (default: the Dockerfile's CMD, the closed-loop demo).
#   docker run --rm rbfntsm:jazzy                                  # the demo
#   docker run --rm rbfntsm:jazzy rbfntsm-check-tde --robot ur5    # any executable
#   docker run --rm -it rbfntsm:jazzy bash                         # a shell
set -eo pipefail

# setup.bash files are not `set -u` clean; source them before any -u.
# shellcheck disable=SC1091
source "/opt/ros/${ROS_DISTRO:-jazzy}/setup.bash"
workspace="${RBFNTSM_HOME:-/home/rbfntsm/rbfntsm}/ros2_ws/install/setup.bash"
if [ -f "$workspace" ]; then
    # shellcheck disable=SC1090
    source "$workspace"
else
    echo "entrypoint: no workspace at $workspace (colcon build not run?)" >&2
fi

# The executables by name too (ros2 run finds them either way).
for dir in "${RBFNTSM_HOME:-/home/rbfntsm/rbfntsm}"/ros2_ws/install/*/lib/*; do
    [ -d "$dir" ] && PATH="$PATH:$dir"
done
export PATH

# DDS discovery stays inside the container unless the caller says otherwise.
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"

if [ "$#" -eq 0 ]; then
    set -- bash
fi
exec "$@"
