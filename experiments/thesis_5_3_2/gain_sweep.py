"""How the verge-slope comparison depends on the controllers' gains: 200 trials of ``slope18_verge`` per setting.

Fuzzy: tau_0 in {0.005, 0.01, 0.02} N m x omega_0 in {0.05, 0.1, 0.2} rad/s; PI: Kp in {0.25, 0.5, 1.0} N m s/rad x
Ki in {0.5, 1.0, 2.0} N m/rad (defaults: tau_0 0.01, omega_0 0.1; Kp 0.5, Ki 1.0). Seed 1, the randomisation of
``rover-eval``. Prints one line per setting (success rate, outcome counts, mean slip) and writes them to
``gain_sweep.txt`` next to this file. About a minute on 2 cores::

    OMP_NUM_THREADS=1 .venv/bin/python experiments/thesis_5_3_2/gain_sweep.py
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from rover_traction.registry import make_controller
from rover_traction.fuzzy import FuzzyParams
from rover_traction.pi import PIParams
from rover_traction.simulation import Outcome, simulate
from rover_traction.tasks import make_task

TRIALS = 200
SEED = 1
FUZZY = [(tau, omega) for tau in (0.005, 0.01, 0.02) for omega in (0.05, 0.1, 0.2)]
PI = [(kp, ki) for kp in (0.25, 0.5, 1.0) for ki in (0.5, 1.0, 2.0)]


def _run(setting):
    kind, a, b = setting
    if kind == "fuzzy":
        controller = make_controller("fuzzy", FuzzyParams(tau_0_nm=a, omega_0_rad_s=b))
        label = f"fuzzy tau_0 {a:.3f} N m, omega_0 {b:.2f} rad/s"
    else:
        controller = make_controller("pi", PIParams(kp_nm_s_per_rad=a, ki_nm_per_rad=b))
        label = f"pi    Kp {a:.2f} N m s/rad, Ki {b:.1f} N m/rad  "
    trials = simulate(make_task("slope18_verge"), controller, n_trials=TRIALS, seed=SEED).trials
    counts = {o.name: int(np.sum(trials.outcome == o)) for o in Outcome if np.any(trials.outcome == o)}
    rate = 100.0 * counts.get("REACHED", 0) / TRIALS
    return f"{label}: {rate:5.1f} %  {counts}  mean slip {trials.mean_slip.mean():.3f}"


def main() -> None:
    settings = [("fuzzy", a, b) for a, b in FUZZY] + [("pi", a, b) for a, b in PI]
    lines = []
    with ProcessPoolExecutor(2) as pool:
        for line in pool.map(_run, settings):
            print(line, flush=True)
            lines.append(line)
    (Path(__file__).with_name("gain_sweep.txt")).write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
