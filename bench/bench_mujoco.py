"""Benchmark of the MuJoCo dynamic plant (rover_traction.mujoco_plant) beside the quasi-static one.

Prints, for both plants driven by :func:`rover_traction.simulation.simulate`:

(a) one trial of a 60 s flat task at 100 Hz per controller (the goal beyond reach, so that the trial runs to its
    time limit): the wall time of the loop, microseconds per control period and the real-time factor; for the
    MuJoCo plant also its construction (model generation and compilation, the start postures, 0.2 s of settling);
(b) 200 randomised trials of slope18 with one controller on 2 worker processes (two batches of 100 with their own
    seeds): the wall time, each worker's, the outcomes and the simulated time per wall second;

and the ratio of the MuJoCo plant's figures to the quasi-static plant's.

Run from the repository root (the venv's interpreter, one BLAS thread per process)::

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_mujoco.py [--trials 200]

(b) takes about 6 minutes on 2 cores for the MuJoCo plant (its trials run 20-45 s of simulated time each).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from rover_traction import simulation  # noqa: E402
from rover_traction.registry import make_controller  # noqa: E402
from rover_traction.mujoco_plant import MujocoPlant  # noqa: E402

PLANTS = {"quasi_static": None, "mujoco": MujocoPlant}
CONTROLLERS = ("fuzzy", "pi")


def _batch(args: tuple[str, str, str, int, int, dict]) -> tuple[float, np.ndarray, float]:
    """One worker's share of (b): ``n`` trials of a task (with ``overrides``); its wall time, outcomes and
    simulated seconds."""
    plant, task_name, controller, n, seed, overrides = args
    task = simulation.make_task(task_name, **overrides)
    t0 = time.perf_counter()
    res = simulation.simulate(task, make_controller(controller), n_trials=n, seed=seed, plant=PLANTS[plant])
    return time.perf_counter() - t0, res.trials.outcome, float(res.trials.time_s.sum())


def run(trial_s: float = 60.0, trials: int = 200, jobs: int = 2, batch_task: str = "slope18",
        batch_controller: str = "pi", seed: int = 1, repeats: int = 1, out=print) -> dict:
    """Run (a) and (b) (skipped with ``trials=0``), print them with ``out`` and return the figures by name."""
    figures: dict = {}
    task = simulation.make_task("flat", goal_distance_m=1.8, time_limit_s=trial_s)
    periods = int(math.ceil(task.time_limit_s * 100.0 - 1e-9))
    out(f"(a) one trial of flat, {task.time_limit_s:g} s at 100 Hz ({periods} periods), goal beyond reach")
    t0 = time.perf_counter()
    MujocoPlant(task, n_trials=1, seed=seed)
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    MujocoPlant(task, n_trials=1, seed=seed)
    figures["mujoco_build_s"] = time.perf_counter() - t0
    out(f"  mujoco plant built in {figures['mujoco_build_s']:.3f} s (model, start posture, settling; the first in "
        f"the process {first:.3f} s, loading the compiled step kernels)")
    simulation.simulate(task, make_controller("pi"), n_trials=1, seed=seed)      # tables, compiled steps
    for name in CONTROLLERS:
        for plant in PLANTS:
            best = math.inf
            for _ in range(repeats):
                t0 = time.perf_counter()
                res = simulation.simulate(task, make_controller(name), n_trials=1, seed=seed, plant=PLANTS[plant])
                best = min(best, time.perf_counter() - t0)
            figures[f"loop_{plant}_{name}_s"] = best
            outcome = simulation.Outcome(int(res.trials.outcome[0])).name
            out(f"  {name:5s} {plant:12s}: {res.steps} periods in {best:7.3f} s ({best / res.steps * 1e6:6.0f} us per "
                f"period, {task.time_limit_s / best:6.1f}x real time; {outcome}, {res.trials.distance_m[0]:.3f} m)")
        ratio = figures[f"loop_mujoco_{name}_s"] / figures[f"loop_quasi_static_{name}_s"]
        figures[f"loop_ratio_{name}"] = ratio
        out(f"  {name:5s} mujoco / quasi_static: {ratio:.1f}x the wall time")
    if trials <= 0:
        return figures
    share = [trials // jobs + (1 if k < trials % jobs else 0) for k in range(jobs)]
    out(f"\n(b) {trials} trials of {batch_task} with {batch_controller} on {jobs} worker processes "
        f"({' + '.join(map(str, share))})")
    pool = ProcessPoolExecutor(max_workers=jobs) if jobs > 1 else None
    mapped = pool.map if pool is not None else map                       # one job: in this process
    with pool or contextlib.nullcontext():
        for plant in PLANTS:                                              # start the workers, load each plant
            list(mapped(_batch, [(plant, "flat", "pi", 1, 0, dict(time_limit_s=0.1))] * jobs))
        for plant in PLANTS:
            t0 = time.perf_counter()
            parts = list(mapped(_batch, [(plant, batch_task, batch_controller, n, seed + k, {})
                                         for k, n in enumerate(share) if n > 0]))
            wall = time.perf_counter() - t0
            outcomes = np.concatenate([o for _, o, _ in parts])
            simulated = sum(s for _, _, s in parts)
            figures[f"batch_{plant}_s"] = wall
            figures[f"batch_{plant}_reached"] = int(np.sum(outcomes == simulation.Outcome.REACHED))
            counts = ", ".join(f"{o.name} {int(np.sum(outcomes == o))}" for o in simulation.Outcome
                               if np.any(outcomes == o))
            out(f"  {plant:12s}: {wall:7.1f} s wall (workers {', '.join(f'{t:.1f}' for t, _, _ in parts)} s; "
                f"{simulated:.0f} s simulated, {simulated / wall:.0f}x real time; {counts})")
    figures["batch_ratio"] = figures["batch_mujoco_s"] / figures["batch_quasi_static_s"]
    out(f"  mujoco / quasi_static: {figures['batch_ratio']:.1f}x the wall time")
    return figures


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--trial-s", type=float, default=60.0, help="simulated time of (a), s")
    p.add_argument("--repeats", type=int, default=1, help="timing repeats of (a) (best kept)")
    p.add_argument("--trials", type=int, default=200, help="trials of (b); 0 skips it")
    p.add_argument("--jobs", type=int, default=2, help="worker processes of (b)")
    p.add_argument("--batch-task", default="slope18", choices=simulation.TASK_NAMES[:-1], help="task of (b)")
    p.add_argument("--batch-controller", default="pi", choices=CONTROLLERS, help="controller of (b)")
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args(argv)
    print(f"bench_mujoco: python {sys.version.split()[0]}, numpy {np.__version__}, mujoco {mujoco.__version__}, "
          f"OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS')}")
    run(trial_s=args.trial_s, trials=args.trials, jobs=args.jobs, batch_task=args.batch_task,
        batch_controller=args.batch_controller, seed=args.seed, repeats=args.repeats)
    return 0


if __name__ == "__main__":
    sys.exit(main())
