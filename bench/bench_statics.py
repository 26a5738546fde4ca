"""Benchmark of the full quasi-static analysis: posture (2.4), statics with the power-optimal torques (3.2-3.4) and
stability (3.5.1) for the planner's 30,000 poses, and how the thesis's 3.4.2 search compares with the optimum.

Run from the repository root::

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_statics.py [--poses 30000]

Target (issue): posture, statics (power objective) and stability for 30,000 poses on rough terrain in at most 2 s
on one core.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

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
    p.add_argument("--contact", choices=("plane", "exact"), default="plane")
    p.add_argument("--correlation-m", type=float, default=0.2)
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
    t0 = time.perf_counter()
    batch = solve_posture_batch(t, g, x, y, yaw, contact=args.contact)
    t1 = time.perf_counter()
    stat = solve_statics(t, g, batch, mu=args.mu, objective="power")
    t2 = time.perf_counter()
    stab = stability_margin(batch, g)
    t3 = time.perf_counter()
    total = t3 - t0
    print(f"  posture {t1 - t0:.3f} s, statics (power) {t2 - t1:.3f} s, stability {t3 - t2:.3f} s: "
          f"total {total:.3f} s ({total / n * 1e6:.1f} us/pose)")
    print(f"  target 2.0 s: {'MET' if total <= 2.0 else 'MISSED'} (ratio {total / 2.0:.2f})")
    print(f"  feasible {stat.feasible.mean() * 100:.1f} %, median power {np.nanmedian(stat.power_w) * 1e3:.2f} mW, "
          f"min support margin {np.nanmin(stab.support_margin):.3f}")
    # Scalar path and batch speed-up.
    m = min(args.scalar_poses, n)
    t4 = time.perf_counter()
    for i in range(m):
        pose = solve_posture(t, g, x[i], y[i], yaw[i], contact=args.contact)
        solve_statics(t, g, pose, mu=args.mu)
        stability_margin(pose, g)
    scalar = (time.perf_counter() - t4) / m
    print(f"  scalar (one pose at a time): {scalar * 1e3:.2f} ms/pose; batch speed-up {scalar / (total / n):.0f}x")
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
