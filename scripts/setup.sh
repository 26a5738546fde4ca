#!/usr/bin/env bash
# One-command set-up of the development environment, safe to run again:
#
#   1. .venv at the repository root, made with the system python3 (CPython 3.11),
#      if it is missing;
#   2. the pinned requirements.txt installed into it;
#   3. the four packages made importable from it: a .pth file in the venv's
#      site-packages lists the package roots, so source edits take effect at once;
#   4. the colcon workspace ros_ws/ built with the venv's colcon
#      (--symlink-install), which gives the ament index and the `ros2 run`
#      layout install/<pkg>/lib/<pkg>/<executable>;
#   5. the compiled kernels (numba) built into numba's cache (__pycache__ beside their modules): the simulator's
#      control period, the exact-contact posture solve and the torque distribution.
#   6. the independent bag reader's npm packages (tests/js, Foxglove's MCAP and
#      ROS 2 CDR libraries) installed with `npm ci` from the committed lock file.
#      Without node/npm the step is skipped with a message, unless
#      ROVER_REQUIRE_ROS is set (then it is an error).
#
# Steps 2, 4, 5 and 6 are skipped when their stamp file holds the hash of the same
# inputs (requirements.txt and the interpreter for step 2; the package manifests,
# setup files, Python package folders and data files for step 4; the compiled
# modules for step 5; the lock file and node's version for step 6), so a second
# run takes well under a second.
#
# Environment: PYTHON picks the interpreter that creates the venv (default
# python3, then python3.11); ROS_AUTOMATIC_DISCOVERY_RANGE is exported as
# LOCALHOST unless already set.
set -euo pipefail

. "$(dirname "${BASH_SOURCE[0]}")/env.sh"

say() { printf '[setup] %s\n' "$*"; }
die() { printf '[setup] error: %s\n' "$*" >&2; exit 1; }

REQUIRED_PY="3.11"
SITE="$ROVER_VENV/lib/python$REQUIRED_PY/site-packages"
REQ_STAMP="$ROVER_VENV/.rover-requirements.sha256"
WS_STAMP="$ROVER_WS/install/.rover-workspace.sha256"

hash_stdin() { sha256sum | cut -d' ' -f1; }

# Serialise concurrent set-ups of the same checkout (two test runs at once).
if command -v flock >/dev/null 2>&1; then
    exec 9>"$ROVER_ROOT/.setup.lock"
    if ! flock -n 9; then
        say "another set-up of this checkout is running; waiting for it"
        flock 9
    fi
fi

# --- 1. the virtual environment ------------------------------------------------
venv_ok() {
    [ -x "$ROVER_VENV/bin/python" ] || return 1
    [ -f "$ROVER_VENV/pyvenv.cfg" ] || return 1
    # A venv is not relocatable: it must have been made for this path.
    grep -qF "VIRTUAL_ENV=\"$ROVER_VENV\"" "$ROVER_VENV/bin/activate" 2>/dev/null || return 1
    grep -qE "^version(_info)? *= *$REQUIRED_PY\." "$ROVER_VENV/pyvenv.cfg" || return 1
}

pick_python() {
    local candidate
    for candidate in ${PYTHON:-} python3 "python$REQUIRED_PY"; do
        command -v "$candidate" >/dev/null 2>&1 || continue
        if [ "$("$candidate" -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null)" = "$REQUIRED_PY" ]; then
            printf '%s\n' "$candidate"
            return 0
        fi
    done
    return 1
}

if ! venv_ok; then
    if [ -e "$ROVER_VENV" ]; then
        say "$ROVER_VENV is not a Python $REQUIRED_PY venv made for this path; recreating it"
        rm -rf "$ROVER_VENV"
    fi
    PY="$(pick_python)" || die "no Python $REQUIRED_PY interpreter found (tried \$PYTHON, python3, python$REQUIRED_PY); the ROS 2 Jazzy wheels need CPython $REQUIRED_PY"
    say "creating $ROVER_VENV with $(command -v "$PY") ($("$PY" --version 2>&1))"
    "$PY" -m venv "$ROVER_VENV"
fi

# --- 2. pinned requirements ------------------------------------------------------
req_hash="$( { cat "$ROVER_ROOT/requirements.txt"; cat "$ROVER_VENV/pyvenv.cfg"; } | hash_stdin )"
if [ "$(cat "$REQ_STAMP" 2>/dev/null)" != "$req_hash" ]; then
    say "installing requirements.txt into .venv (log: .venv/pip-install.log)"
    start=$SECONDS
    if ! "$ROVER_VENV/bin/python" -m pip install --disable-pip-version-check \
            -r "$ROVER_ROOT/requirements.txt" >"$ROVER_VENV/pip-install.log" 2>&1; then
        grep -v "is ignored: it is neither a file nor a directory" "$ROVER_VENV/pip-install.log" | tail -n 40 >&2
        die "pip could not install requirements.txt (full log: $ROVER_VENV/pip-install.log)"
    fi
    printf '%s\n' "$req_hash" >"$REQ_STAMP"
    say "requirements installed in $((SECONDS - start)) s"
else
    say "requirements up to date"
fi

# --- 3. the packages importable from the venv -----------------------------------
pth="$SITE/rover_workspace.pth"
pth_text=""
for pkg in $ROVER_PACKAGES; do
    pth_text+="$ROVER_ROOT/$pkg"$'\n'
done
if [ "$(cat "$pth" 2>/dev/null)"$'\n' != "$pth_text" ]; then
    say "writing $pth (the package roots on sys.path)"
    printf '%s' "$pth_text" >"$pth"
fi

# --- 4. the colcon workspace -----------------------------------------------------
mkdir -p "$ROVER_WS/src"
for pkg in $ROVER_PACKAGES; do
    link="$ROVER_WS/src/$pkg"
    if [ "$(readlink "$link" 2>/dev/null)" != "../../$pkg" ]; then
        say "linking ros_ws/src/$pkg -> ../../$pkg"
        rm -rf "$link"
        ln -s "../../$pkg" "$link"
    fi
done

ws_inputs() {
    # Everything that changes what `colcon build --symlink-install` installs.
    printf 'root %s\n' "$ROVER_ROOT"
    cat "$REQ_STAMP"
    local pkg
    for pkg in $ROVER_PACKAGES; do
        printf '== %s\n' "$pkg"
        cat "$ROVER_ROOT/$pkg/package.xml" "$ROVER_ROOT/$pkg/setup.py" "$ROVER_ROOT/$pkg/setup.cfg"
        (cd "$ROVER_ROOT/$pkg" && find . \( -name build -o -name '*.egg-info' -o -name __pycache__ \) -prune \
            -o \( -name __init__.py -o -path './resource/*' -o -path './config/*' -o -path './launch/*' \) -print | LC_ALL=C sort)
    done
}
ws_hash="$(ws_inputs | hash_stdin)"
if [ "$(cat "$WS_STAMP" 2>/dev/null)" != "$ws_hash" ]; then
    if [ -f "$ROVER_WS/build/.rover-root" ] && [ "$(cat "$ROVER_WS/build/.rover-root")" != "$ROVER_ROOT" ]; then
        say "ros_ws was built for another checkout; removing build/ install/ log/"
        rm -rf "$ROVER_WS/build" "$ROVER_WS/install" "$ROVER_WS/log"
    fi
    say "building ros_ws with colcon (--symlink-install; log: ros_ws/log/latest_build)"
    start=$SECONDS
    mkdir -p "$ROVER_WS/build"
    printf '%s\n' "$ROVER_ROOT" >"$ROVER_WS/build/.rover-root"
    if ! (cd "$ROVER_WS" && PATH="$ROVER_VENV/bin:$PATH" "$ROVER_VENV/bin/colcon" build --symlink-install); then
        die "colcon build failed in $ROVER_WS (see ros_ws/log/latest_build)"
    fi
    printf '%s\n' "$ws_hash" >"$WS_STAMP"
    say "ros_ws built in $((SECONDS - start)) s"
else
    say "ros_ws up to date"
fi

# --- 5. the compiled kernels -------------------------------------------------------
# numba compiles them on first use (about a minute together) into its on-disk cache, __pycache__ beside each
# module; do it once here, not in the first test or node that runs, and again only when the compiled code or the
# requirements change. A process then loads them in about a second. (ROVER_MODEL_COMPILED=0 at run time selects
# rover_model's numpy reference; the cache is built whatever it says.)
JIT_STAMP="$ROVER_VENV/.rover-compiled-step.sha256"
jit_hash="$( { cat "$REQ_STAMP"; cat "$ROVER_ROOT/rover_model/rover_model/planar.py" \
               "$ROVER_ROOT/rover_model/rover_model/jit.py" \
               "$ROVER_ROOT/rover_model/rover_model/contact_kernel.py" \
               "$ROVER_ROOT/rover_model/rover_model/statics_kernel.py" \
               "$ROVER_ROOT/rover_traction/rover_traction/simulation.py"; } | hash_stdin )"
if [ "$(cat "$JIT_STAMP" 2>/dev/null)" != "$jit_hash" ]; then
    say "compiling the simulator's control period, the exact-contact posture and the torque distribution (numba cache)"
    start=$SECONDS
    if ! env -u ROVER_MODEL_COMPILED "$ROVER_VENV/bin/python" -c "
from rover_traction.simulation import _compiled_advance
from rover_model import contact_kernel, statics_kernel
assert _compiled_advance() is not None, 'the simulator step'
assert contact_kernel.compiled() is not None, 'the exact-contact posture kernel'
assert statics_kernel.compiled() is not None, 'the torque distribution kernel'"; then
        die "a compiled kernel did not build"
    fi
    printf '%s\n' "$jit_hash" >"$JIT_STAMP"
    say "compiled in $((SECONDS - start)) s"
fi

# --- 6. the independent bag reader (npm) ---------------------------------------
JS_DIR="$ROVER_ROOT/tests/js"
JS_STAMP="$JS_DIR/node_modules/.rover-npm.sha256"
if command -v node >/dev/null 2>&1 && command -v npm >/dev/null 2>&1; then
    js_hash="$( { cat "$JS_DIR/package-lock.json"; node --version; } | hash_stdin )"
    if [ "$(cat "$JS_STAMP" 2>/dev/null)" != "$js_hash" ]; then
        say "installing the bag reader's npm packages (tests/js; log: tests/js/npm-ci.log)"
        start=$SECONDS
        if ! (cd "$JS_DIR" && npm ci --no-audit --no-fund >"$JS_DIR/npm-ci.log" 2>&1); then
            tail -n 20 "$JS_DIR/npm-ci.log" >&2
            die "npm ci failed in tests/js (full log: tests/js/npm-ci.log)"
        fi
        printf '%s\n' "$js_hash" >"$JS_STAMP"
        say "npm packages installed in $((SECONDS - start)) s"
    fi
elif [ -n "${ROVER_REQUIRE_ROS:-}" ] && [ "${ROVER_REQUIRE_ROS}" != 0 ]; then
    die "node and npm are needed for the independent bag reader (tests/js); install Node.js 18 or newer"
else
    say "node/npm not found: skipping the bag reader's npm packages (the tests that use it will skip)"
fi

say "ready: $ROVER_VENV/bin/python; ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE"
