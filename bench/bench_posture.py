"""Benchmark of the 3-D inverse kinematics (thesis 2.4) with stability (3.5.1), the planner's workload.

The thesis's planner calls the model about 30,000 times per plan (2.3). This prints, for a seeded rough terrain:

* the time to solve 30,000 postures with their stability margins in one batch, per contact model;
* the per-pose time of the scalar call (one pose at a time) and the batch speed-up over it;
* the closure residuals reached and how often the plane model needed the exact one.

Run from the repository root (the venv's interpreter, one thread for BLAS so that "one core" holds)::

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_posture.py [--poses 30000]

Target (issue): 30,000 postures with stability in at most 1 s on one core of this machine.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

from rover_model import terrain as terrain_mod
from rover_model.geometry import preset
from rover_model.kinematics import solve_posture, solve_posture_batch
from rover_model.stability import stability_margin


def _poses(rng, n, terrain, margin):
    x = rng.uniform(terrain.x_min_m + margin, terrain.x_max_m - margin, n)
    y = rng.uniform(terrain.y_min_m + margin, terrain.y_max_m - margin, n)
    yaw = rng.uniform(-math.pi, math.pi, n)
    return x, y, yaw


def _best_of(fn, repeats):
    best = math.inf
    out = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--poses", type=int, default=30000, help="poses in the batch")
    p.add_argument("--scalar-poses", type=int, default=200, help="poses timed one at a time")
    p.add_argument("--geometry", default="fsrl", help="geometry preset")
    p.add_argument("--correlation-m", type=float, nargs="+", default=[0.2, 0.1],
                   help="correlation lengths of the rough terrains, m (rms height 0.01 m)")
    p.add_argument("--repeats", type=int, default=3, help="timing repeats (best kept)")
    p.add_argument("--seed", type=int, default=7)
    args = p.parse_args(argv)
    g = preset(args.geometry)
    print(f"bench_posture: {args.poses} poses, geometry {g.name}, python {sys.version.split()[0]}, "
          f"numpy {np.__version__}, OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')}")
    target_s = 1.0
    for corr in args.correlation_m:
        t = terrain_mod.random_rough(rms_height_m=0.01, correlation_length_m=corr, seed=args.seed, length_m=3.0,
                                     width_m=3.0, spacing_m=g.wheel_radius_m / 2)
        rng = np.random.default_rng(args.seed)
        x, y, yaw = _poses(rng, args.poses, t, g.wheelbase_m + 0.15)
        print(f"\nterrain: {t.name}")
        for contact in ("plane", "exact"):
            n = args.poses if contact == "plane" else min(args.poses, 3000)

            def work():
                batch = solve_posture_batch(t, g, x[:n], y[:n], yaw[:n], contact=contact)
                return batch, stability_margin(batch, g)

            repeats = args.repeats if contact == "plane" else 1
            elapsed, (batch, stab) = _best_of(work, repeats)
            t_post, _ = _best_of(lambda: solve_posture_batch(t, g, x[:n], y[:n], yaw[:n], contact=contact), 1)
            scaled = elapsed * args.poses / n
            ok = batch.ok
            line = (f"  {contact:5s}: {n} postures + stability in {elapsed:.3f} s ({elapsed / n * 1e6:.1f} us/pose; "
                    f"posture alone {t_post:.3f} s)")
            if n != args.poses:
                line += f" -> {scaled:.2f} s for {args.poses}"
            print(line)
            print(f"         solved {ok.sum()}/{n}, max residual {np.nanmax(batch.residual_m[ok]):.2e} m, "
                  f"mean iterations {batch.iterations[ok].mean():.1f}, exact fallbacks {batch.exact_fallback.sum()}, "
                  f"min support margin {np.nanmin(stab.support_margin[ok]):.3f}")
            if contact == "plane":
                print(f"         target {target_s:.1f} s for 30,000: {'MET' if scaled <= target_s else 'MISSED'} "
                      f"(ratio {scaled / target_s:.2f})")
            m = min(args.scalar_poses, n)
            t0 = time.perf_counter()
            for i in range(m):
                solve_posture(t, g, x[i], y[i], yaw[i], contact=contact)
            scalar = (time.perf_counter() - t0) / m
            print(f"         scalar solve_posture: {scalar * 1e6:.0f} us/pose; batch speed-up "
                  f"{scalar / (t_post / n):.1f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
