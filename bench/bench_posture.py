"""Benchmark of the 3-D inverse kinematics (thesis 2.4) with stability (3.5.1), the planner's workload.

The thesis's planner calls the model about 30,000 times per plan (2.3). This prints, for seeded rough terrains:

* the time to solve 30,000 postures with their stability margins in one batch, per contact model (``exact``:
  the compiled kernel of ``rover_model.contact_kernel``), with the ratio to the 1 s target for the exact one;
* the exact model's numpy reference on a subset, and the speed-up of the kernel over it;
* one posture at a time (``solve_posture``): from a cold start (random poses) and warm-started from the previous
  pose along a drive (0.25 mm apart, 2.5 cm/s sampled at 100 Hz), with the ratios to 0.3 ms and 0.1 ms;
* the closure residuals reached and how often the plane model needed the exact one.

Run from the repository root (the venv's interpreter, one thread for BLAS so that "one core" holds)::

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_posture.py [--poses 30000]

Targets (issue 14): 30,000 exact-contact postures with stability in at most 1 s on one core of this machine (rough
terrain of rms 0.01 m and correlation 0.1 m); one exact posture in at most 0.3 ms cold and 0.1 ms warm-started.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from unittest import mock

import numpy as np

from rover_model import contact_kernel
from rover_model import terrain as terrain_mod
from rover_model.geometry import preset
from rover_model.kinematics import solve_posture, solve_posture_batch
from rover_model.stability import stability_margin

TARGET_BATCH_S = 1.0
TARGET_COLD_S = 0.3e-3
TARGET_WARM_S = 0.1e-3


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


def _verdict(value, target):
    return f"{'MET' if value <= target else 'MISSED'} (ratio {value / target:.2f})"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--poses", type=int, default=30000, help="poses in the batch")
    p.add_argument("--reference-poses", type=int, default=300, help="poses solved by the numpy reference")
    p.add_argument("--scalar-poses", type=int, default=400, help="poses timed one at a time")
    p.add_argument("--geometry", default="fsrl", help="geometry preset")
    p.add_argument("--correlation-m", type=float, nargs="+", default=[0.1, 0.2],
                   help="correlation lengths of the rough terrains, m (rms height 0.01 m)")
    p.add_argument("--repeats", type=int, default=3, help="timing repeats (best kept)")
    p.add_argument("--seed", type=int, default=7)
    args = p.parse_args(argv)
    g = preset(args.geometry)
    if contact_kernel.compiled() is None:
        print("bench_posture: the compiled kernel is not available (ROVER_MODEL_COMPILED=0 or numba failed)",
              file=sys.stderr)
        return 1
    print(f"bench_posture: {args.poses} poses, geometry {g.name}, python {sys.version.split()[0]}, "
          f"numpy {np.__version__}, OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')}")
    for corr in args.correlation_m:
        t = terrain_mod.random_rough(rms_height_m=0.01, correlation_length_m=corr, seed=args.seed, length_m=3.0,
                                     width_m=3.0, spacing_m=g.wheel_radius_m / 2)
        rng = np.random.default_rng(args.seed)
        x, y, yaw = _poses(rng, args.poses, t, g.wheelbase_m + 0.15)
        print(f"\nterrain: {t.name}")
        for contact in ("exact", "plane"):
            def work():
                batch = solve_posture_batch(t, g, x, y, yaw, contact=contact)
                return batch, stability_margin(batch, g)

            elapsed, (batch, stab) = _best_of(work, args.repeats)
            t_post, _ = _best_of(lambda: solve_posture_batch(t, g, x, y, yaw, contact=contact), args.repeats)
            ok = batch.ok
            print(f"  {contact:5s}: {args.poses} postures + stability in {elapsed:.3f} s "
                  f"({elapsed / args.poses * 1e6:.1f} us/pose; posture alone {t_post:.3f} s)")
            print(f"         solved {ok.sum()}/{args.poses}, max residual {np.nanmax(batch.residual_m[ok]):.2e} m, "
                  f"mean iterations {batch.iterations[ok].mean():.1f}, exact fallbacks {batch.exact_fallback.sum()}, "
                  f"min support margin {np.nanmin(stab.support_margin[ok]):.3f}")
            if contact == "exact":
                print(f"         target {TARGET_BATCH_S:.1f} s for 30,000: "
                      f"{_verdict(elapsed * 30000 / args.poses, TARGET_BATCH_S)}")
                m = min(args.reference_poses, args.poses)
                with mock.patch.object(contact_kernel, "compiled", lambda: None):
                    t_ref, _ = _best_of(lambda: solve_posture_batch(t, g, x[:m], y[:m], yaw[:m]), 1)
                print(f"         numpy reference: {t_ref / m * 1e3:.2f} ms/pose ({m} poses); the kernel is "
                      f"{t_ref / m / (t_post / args.poses):.0f}x faster")
        # One pose at a time, exact contact: cold (random poses), warm-started along a drive.
        m = min(args.scalar_poses, args.poses)
        solve_posture(t, g, x[0], y[0], yaw[0])
        t0 = time.perf_counter()
        for i in range(m):
            solve_posture(t, g, x[i], y[i], yaw[i])
        cold = (time.perf_counter() - t0) / m
        s = np.arange(m + 1) * 2.5e-4
        heading = 0.4 + 1.5 * s
        px, py = 1.0 + s * np.cos(heading), 1.2 + s * np.sin(heading)
        previous = solve_posture(t, g, px[0], py[0], heading[0])
        iterations = []
        t0 = time.perf_counter()
        for i in range(1, m + 1):
            previous = solve_posture(t, g, px[i], py[i], heading[i], previous=previous)
            iterations.append(previous.iterations)
        warm = (time.perf_counter() - t0) / m
        print(f"  solve_posture, exact: cold {cold * 1e6:.0f} us/pose, target 0.3 ms: {_verdict(cold, TARGET_COLD_S)}; "
              f"warm-started along a drive {warm * 1e6:.0f} us/pose ({np.mean(iterations):.1f} iterations), "
              f"target 0.1 ms: {_verdict(warm, TARGET_WARM_S)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
