#!/usr/bin/env bash
# Re-run the thesis's controller comparison (5.3.2): 200 randomised trials per task and controller.
# Writes table.txt, results.json and the trial-0 plots next to this script. About 10 minutes on 2 cores.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
"$root/scripts/setup.sh" >/dev/null
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MPLBACKEND=Agg
"$root/.venv/bin/python" -m rover_traction.evaluation \
    --task slope18 slope18_verge step_then_slope --controller fuzzy pi --trials 200 --seed 1 --jobs 2 \
    --json "$here/results.json" --plot-dir "$here/plots" | tee "$here/table.txt"
