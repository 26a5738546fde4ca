#!/usr/bin/env bash
# The main job: set up (see scripts/setup.sh), then run the whole node suite on
# the default scenario, as `ros2 run rover_nodes stack` does on a ROS 2
# install: the colcon workspace's environment, then the installed executable.
# Extra arguments go to the stack, e.g.
#
#     ./scripts/run.sh --help
#     ./scripts/run.sh --scenario step_then_slope --controller pi --lockstep
#     ./scripts/run.sh --switch-controller 20:pi        # a controller switch, recorded
#     ./scripts/run.sh --no-bag                         # do not record the run
#
# The run is recorded into a new bag under bags/ of this checkout (ROVER_BAG_DIR
# chooses another folder; --bag PATH one bag); the stack prints where.
set -euo pipefail

"$(dirname "${BASH_SOURCE[0]}")/setup.sh"
. "$(dirname "${BASH_SOURCE[0]}")/env.sh"

export ROVER_BAG_DIR="${ROVER_BAG_DIR:-$ROVER_ROOT/bags}"

set +u   # the workspace's setup scripts read unset variables
. "$ROVER_WS/install/setup.bash"
set -u
exec "$ROVER_WS/install/rover_nodes/lib/rover_nodes/stack" "$@"
