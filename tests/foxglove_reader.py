"""Read a bag with the independent reader of ``tests/js`` (Foxglove's MCAP and ROS 2 CDR libraries, on Node.js).

``scripts/setup.sh`` installs its npm packages (``npm ci``).  Where node or the packages are missing, the test
skips, or fails under ``ROVER_REQUIRE_ROS`` (as ``scripts/test.sh`` runs), like the ROS tests.
"""

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

JS_DIR = Path(__file__).resolve().parent / "js"
"""The reader's folder (package.json, package-lock.json, read_bag.mjs)."""


def _unavailable(reason):
    if os.environ.get("ROVER_REQUIRE_ROS", "") not in ("", "0"):
        pytest.fail(f"{reason} (ROVER_REQUIRE_ROS is set, so this fails instead of skipping)")
    pytest.skip(reason)


def _run(bag, extra=(), timeout_s=120):
    node = shutil.which("node")
    if node is None:
        _unavailable("node is not installed; the independent bag reader needs Node.js 18 or newer")
    if not (JS_DIR / "node_modules" / "@mcap" / "core").is_dir():
        _unavailable("tests/js/node_modules is missing; ./scripts/setup.sh installs it (npm ci)")
    return subprocess.run([node, str(JS_DIR / "read_bag.mjs"), str(bag), *extra], capture_output=True, text=True,
                          timeout=timeout_s, cwd=JS_DIR)


def foxglove_read(bag, all_messages=()):
    """The reader's JSON for the bag folder ``bag``; the test fails with the reader's reason if it refuses.

    Parameters
    ----------
    bag : path
    all_messages : sequence of str
        Topics whose every decoded message the JSON lists (under ``topics[t]["messages"]``).
    """
    done = _run(bag, ["--all-messages", *all_messages] if all_messages else [])
    assert done.returncode == 0, f"the independent reader refused {bag}: {done.stderr.strip()}"
    return json.loads(done.stdout)


def foxglove_refuses(bag):
    """The reader's one-line reason for refusing ``bag`` ("" if it read it)."""
    done = _run(bag)
    return done.stderr.strip() if done.returncode else ""
