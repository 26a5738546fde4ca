"""Benchmark of the full quasi-static analysis: posture (2.4), statics (3.2-3.4) and stability (3.5.1) for the
planner's 30,000 poses, and how the thesis's 3.4.2 search compares with the optimum.

For each objective (``traction``: least largest slip ratio; ``power``: the winding-power optimum) it prints the
time of posture + statics + stability of 30,000 poses on one core, the statics' numpy reference on a subset, and
one pose at a time.

Run from the repository root::

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_statics.py [--poses 30000]

Target (issue 14): exact-contact posture, statics with the traction objective and stability for 30,000 poses on
rough terrain (rms 0.01 m, correlation 0.1 m) in at most 2 s on one core.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from unittest import mock

import numpy as np

from rover_model import statics_kernel
from rover_model import terrain as terrain_mod
from rover_model.geometry import preset
from rover_model.kinematics import solve_posture, solve_posture_batch
from rover_model.stability import stability_margin
from rover_model.statics import solve_statics


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--poses", type=int, default=30000)
    p.add_argument("--scalar-poses", type=int, default=100)
    p.add_argument("--contact", choices=("plane", "exact"), default="exact")
    p.add_argument("--correlation-m", type=float, default=0.1)
    p.add_argument("--reference-poses", type=int, default=1000, help="poses analysed by the numpy statics")
    p.add_argument("--repeats", type=int, default=3, help="timing repeats (best kept)")
    p.add_argument("--mu", type=float, default=0.6)
    p.add_argument("--seed", type=int, default=7)
    args = p.parse_args(argv)
    g = preset("fsrl")
    t = terrain_mod.random_rough(rms_height_m=0.01, correlation_length_m=args.correlation_m, seed=args.seed,
                                 length_m=3.0, width_m=3.0, spacing_m=g.wheel_radius_m / 2)
    rng = np.random.default_rng(args.seed)
    n = args.poses
    margin = g.wheelbase_m + 0.15
    x = rng.uniform(t.x_min_m + margin, t.x_max_m - margin, n)
    y = rng.uniform(t.y_min_m + margin, t.y_max_m - margin, n)
    yaw = rng.uniform(-math.pi, math.pi, n)
    print(f"bench_statics: {n} poses on {t.name}, contact '{args.contact}', mu {args.mu}")
    stat = None
    for objective in ("traction", "power"):
        best = None
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            batch = solve_posture_batch(t, g, x, y, yaw, contact=args.contact)
            t1 = time.perf_counter()
            result = solve_statics(t, g, batch, mu=args.mu, objective=objective)
            t2 = time.perf_counter()
            stab = stability_margin(batch, g)
            t3 = time.perf_counter()
            if best is None or t3 - t0 < best[3] - best[0]:
                best = (t0, t1, t2, t3)
        t0, t1, t2, t3 = best
        total = t3 - t0
        print(f"  {objective}: posture {t1 - t0:.3f} s, statics {t2 - t1:.3f} s, stability {t3 - t2:.3f} s: "
              f"total {total:.3f} s ({total / n * 1e6:.1f} us/pose)")
        if objective == "traction":
            scaled = total * 30000 / n
            print(f"    target 2.0 s for 30,000: {'MET' if scaled <= 2.0 else 'MISSED'} (ratio {scaled / 2.0:.2f})")
        m = min(args.reference_poses, n)
        sub = solve_posture_batch(t, g, x[:m], y[:m], yaw[:m], contact=args.contact)
        with mock.patch.object(statics_kernel, "compiled", lambda: None):
            r0 = time.perf_counter()
            solve_statics(t, g, sub, mu=args.mu, objective=objective)
            ref = time.perf_counter() - r0
        print(f"    statics' numpy reference: {ref / m * 1e6:.0f} us/pose ({m} poses), the compiled "
              f"{(t2 - t1) / n * 1e6:.1f} us/pose: {ref / m / ((t2 - t1) / n):.0f}x")
        print(f"    feasible {result.feasible.mean() * 100:.1f} %, median power "
              f"{np.nanmedian(result.power_w) * 1e3:.2f} mW, median max slip ratio {np.nanmedian(result.max_slip_ratio):.3f}, "
              f"min support margin {np.nanmin(stab.support_margin):.3f}")
        # Scalar path and batch speed-up.
        k = min(args.scalar_poses, n)
        t4 = time.perf_counter()
        for i in range(k):
            pose = solve_posture(t, g, x[i], y[i], yaw[i], contact=args.contact)
            solve_statics(t, g, pose, mu=args.mu, objective=objective)
            stability_margin(pose, g)
        scalar = (time.perf_counter() - t4) / k
        print(f"    scalar (one pose at a time): {scalar * 1e3:.2f} ms/pose; batch speed-up "
              f"{scalar / (total / n):.0f}x")
        if objective == "power":
            stat = result
    # The thesis's search against the exact optimum, on the rover's own postures.
    heur = solve_statics(t, g, batch, mu=args.mu, objective="thesis")
    both = stat.feasible & heur.feasible
    excess = (heur.power_w[both] - stat.power_w[both]) / np.maximum(stat.power_w[both], 1e-300)
    worse = excess > 1e-9
    wrong_infeasible = stat.feasible & ~heur.feasible
    print(f"  thesis 3.4.2 search vs exact power optimum over {stat.feasible.sum()} feasible poses: "
          f"suboptimal {worse.mean() * 100:.1f} %, median excess of those {np.median(excess[worse]) * 100 if worse.any() else 0:.2f} %, "
          f"max {excess.max() * 100 if excess.size else 0:.1f} %, no answer or an infeasible one where an "
          f"equilibrium exists {wrong_infeasible.sum() / max(stat.feasible.sum(), 1) * 100:.2f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
