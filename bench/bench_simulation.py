"""Benchmark of the closed-loop simulator (rover_traction.simulation) against its targets.

Prints, per controller (fuzzy, pi):

(a) one trial of a 60 s flat task at 100 Hz (6000 control periods, each one controller step and one simulator
    step, the goal beyond reach so that the trial runs to its time limit): the wall time of the loop (``simulate``
    with the task's path table already built) and separately that of building the path table (exact inverse
    kinematics every 2 mm along the path), the real-time factor and the ratio to the 0.5 s target;
(b) 200 randomised trials of slope18 on 2 worker processes (two batches of 100 with their own seeds), and the
    ratio to the 120 s target;

and how long the compiled control period took to become ready: compiled into a fresh numba cache (in a child
process), then loaded from that cache (in another one).

Run from the repository root (the venv's interpreter, one BLAS thread per process)::

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_simulation.py [--repeats 3]

Targets: one 60 s task at 100 Hz in at most 0.5 s on one core (>= 120x real time); 200 trials of one task
and controller in at most 2 minutes on the machine's 2 cores.  ``--numpy`` times the numpy batch path instead of
the compiled one (the path used without numba; expect minutes for (b)).
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from rover_traction import simulation  # noqa: E402
from rover_traction.registry import make_controller  # noqa: E402

LOOP_TARGET_S = 0.5
BATCH_TARGET_S = 120.0
CONTROLLERS = ("fuzzy", "pi")

_READY = ("import time; t = time.perf_counter(); from rover_traction import simulation; "
          "k = simulation._compiled_advance(); print(time.perf_counter() - t, k is not None)")


def _jit_ready_s(cache_dir: str) -> tuple[float, bool]:
    """Seconds a fresh process takes to import the simulator and get its compiled step, with numba's cache in
    ``cache_dir``; and whether numba is there."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    out = subprocess.run([sys.executable, "-c", _READY], env=env, capture_output=True, text=True, check=True)
    seconds, available = out.stdout.split()
    return float(seconds), available == "True"


def _batch(args: tuple[str, str, int, int, bool]) -> tuple[float, np.ndarray]:
    """One worker's share of (b): ``n`` trials of a task in one batch; its wall time and outcomes."""
    task_name, controller, n, seed, numpy_path = args
    simulation._COMPILED_STEP = not numpy_path
    task = simulation.make_task(task_name)
    t0 = time.perf_counter()
    res = simulation.simulate(task, make_controller(controller), n_trials=n, seed=seed)
    return time.perf_counter() - t0, res.trials.outcome


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--repeats", type=int, default=3, help="timing repeats of (a) (best kept)")
    p.add_argument("--trials", type=int, default=200, help="trials of (b)")
    p.add_argument("--jobs", type=int, default=2, help="worker processes of (b)")
    p.add_argument("--batch-task", default="slope18", choices=simulation.TASK_NAMES[:-1], help="task of (b)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--numpy", action="store_true", help="time the numpy batch path instead of the compiled one")
    p.add_argument("--skip-batch", action="store_true", help="only (a) and the compile times")
    args = p.parse_args(argv)
    simulation._COMPILED_STEP = not args.numpy
    path = "numpy batch" if args.numpy else "compiled"
    print(f"bench_simulation: {path} path, python {sys.version.split()[0]}, numpy {np.__version__}, "
          f"OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS')}")

    if not args.numpy:
        with tempfile.TemporaryDirectory() as cache:
            cold, available = _jit_ready_s(cache)
            warm, _ = _jit_ready_s(cache)
        if not available:
            print("  numba is not installed: the simulator runs the numpy batch path")
        else:
            print(f"  compiled step ready in a new process: {cold:.1f} s compiling into an empty numba cache, "
                  f"{warm:.2f} s loading it from the cache (import included)")
        simulation._compiled_advance()

    # (a) one 60 s trial of the flat task at 100 Hz.
    task = simulation.make_task("flat", goal_distance_m=1.8, time_limit_s=60.0)
    periods = int(math.ceil(task.time_limit_s * 100.0 - 1e-9))
    simulation._TABLE_CACHE.clear()
    t0 = time.perf_counter()
    simulation.RoverSimulator(task, n_trials=1, seed=args.seed)
    built = time.perf_counter() - t0
    t0 = time.perf_counter()
    simulation.RoverSimulator(task, n_trials=1, seed=args.seed)
    constructed = time.perf_counter() - t0
    print(f"\n(a) one trial of flat, {task.time_limit_s:g} s at 100 Hz ({periods} periods), "
          f"goal {task.goal_distance_m} m")
    print(f"  path table: simulator built in {built:.3f} s with the table, {constructed * 1e3:.1f} ms with it "
          f"cached (holding torques included)")
    for name in CONTROLLERS:
        best = math.inf
        res = None
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            res = simulation.simulate(task, make_controller(name), n_trials=1, seed=args.seed)
            best = min(best, time.perf_counter() - t0)
        outcome = simulation.Outcome(int(res.trials.outcome[0])).name
        print(f"  {name:5s}: {res.steps} periods in {best:.3f} s ({best / res.steps * 1e6:.0f} us per period, "
              f"{task.time_limit_s / best:.0f}x real time; {outcome} at {res.trials.time_s[0]:g} s, "
              f"{res.trials.distance_m[0]:.3f} m); target {LOOP_TARGET_S} s: "
              f"{'MET' if best <= LOOP_TARGET_S else 'MISSED'} (ratio {best / LOOP_TARGET_S:.2f})")

    if args.skip_batch:
        return 0
    # (b) many trials of one task on the worker processes.
    share = [args.trials // args.jobs + (1 if k < args.trials % args.jobs else 0) for k in range(args.jobs)]
    print(f"\n(b) {args.trials} trials of {args.batch_task} on {args.jobs} worker processes "
          f"({' + '.join(map(str, share))})")
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        list(pool.map(_batch, [(args.batch_task, "pi", 1, 0, args.numpy)] * args.jobs))     # start the workers
        for name in CONTROLLERS:
            t0 = time.perf_counter()
            parts = list(pool.map(_batch, [(args.batch_task, name, n, args.seed + k, args.numpy)
                                           for k, n in enumerate(share)]))
            wall = time.perf_counter() - t0
            outcomes = np.concatenate([o for _, o in parts])
            counts = ", ".join(f"{o.name} {int(np.sum(outcomes == o))}" for o in simulation.Outcome
                               if np.any(outcomes == o))
            print(f"  {name:5s}: {wall:.1f} s wall (workers {', '.join(f'{t:.1f}' for t, _ in parts)} s; {counts}); "
                  f"target {BATCH_TARGET_S:g} s: {'MET' if wall <= BATCH_TARGET_S else 'MISSED'} "
                  f"(ratio {wall / BATCH_TARGET_S:.3f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
