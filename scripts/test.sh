#!/usr/bin/env bash
# The tests: set up (see scripts/setup.sh), then run pytest with the venv's
# Python from the repository root. Extra arguments go to pytest, e.g.
#
#     ./scripts/test.sh tests/test_packaging.py -x -q
#
# Exits with pytest's exit code. Every test has a 300 s limit (pytest-timeout;
# override with --timeout=N). ROVER_REQUIRE_ROS=1 is set, so tests that need
# rclpy or colcon fail instead of skipping when those are missing.
set -euo pipefail

"$(dirname "${BASH_SOURCE[0]}")/setup.sh"
. "$(dirname "${BASH_SOURCE[0]}")/env.sh"

export ROVER_REQUIRE_ROS=1
cd "$ROVER_ROOT"
exec "$ROVER_VENV/bin/python" -m pytest --timeout=300 "$@"
