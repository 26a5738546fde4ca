#!/usr/bin/env bash
# The main job: set up (see scripts/setup.sh), then run the posture demo of
# rover_model with the venv's Python. Extra arguments go to the demo, e.g.
#
#     ./scripts/run.sh --help
set -euo pipefail

"$(dirname "${BASH_SOURCE[0]}")/setup.sh"
. "$(dirname "${BASH_SOURCE[0]}")/env.sh"

exec "$ROVER_VENV/bin/python" -m rover_model.demo "$@"
