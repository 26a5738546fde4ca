#!/usr/bin/env bash
# The main job: set up (see scripts/setup.sh), then run the whole node suite on
# the default scenario, as `ros2 run rover_nodes stack` does on a ROS 2
# install: the colcon workspace's environment, then the installed executable.
# Extra arguments go to the stack, e.g.
#
#     ./scripts/run.sh --help
#     ./scripts/run.sh --scenario step_then_slope --controller pi --lockstep
set -euo pipefail

"$(dirname "${BASH_SOURCE[0]}")/setup.sh"
. "$(dirname "${BASH_SOURCE[0]}")/env.sh"

set +u   # the workspace's setup scripts read unset variables
. "$ROVER_WS/install/setup.bash"
set -u
exec "$ROVER_WS/install/rover_nodes/lib/rover_nodes/stack" "$@"
