# Shared settings of scripts/setup.sh, scripts/run.sh and scripts/test.sh.
# Sourced, not executed: it only sets variables and exports, and changes no
# shell options, so it is also safe to source from an interactive shell:
#
#     . scripts/env.sh        # the venv first on PATH, DDS kept on this host
#
# Variables set: ROVER_ROOT (repository root), ROVER_VENV (.venv), ROVER_WS
# (the colcon workspace ros_ws), ROVER_PACKAGES (the four package folders).

ROVER_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)"
ROVER_VENV="$ROVER_ROOT/.venv"
ROVER_WS="$ROVER_ROOT/ros_ws"
ROVER_PACKAGES="rover_model rover_traction rover_msgs_py rover_nodes"

# DDS discovery stays on this machine unless the user chose otherwise.
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"

if [ -d "$ROVER_VENV/bin" ]; then
    export VIRTUAL_ENV="$ROVER_VENV"
    case ":$PATH:" in
        *":$ROVER_VENV/bin:"*) ;;
        *) export PATH="$ROVER_VENV/bin:$PATH" ;;
    esac
fi
