"""Benchmark of the torque distribution (thesis 3.4) and of the planar response (4.2).

Prints the time to distribute the torques of 30,000 random sides with the exact ``power`` and ``traction``
objectives and with the thesis's heuristic, how often and by how much the heuristic misses the power optimum
on the feasible ones, the time of :func:`rover_model.planar.planar_response` on 10,000 sides and of its scalar
path :func:`rover_model.planar.planar_response_one` per side (cold, and warm-started with the answer), and the time of
the ``power`` objective on 60,000 sides (30,000 rover poses, two sides each) against its budget of 0.4 s on
one core.

Run from the repository root, on one core::

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 PYTHONPATH=rover_model python3 bench/bench_distribution.py \
        [--sides 30000] [--seed 1] [--target-sides 60000]

The random sides are rough-terrain configurations of a rover of about 0.7 m wheelbase: contact points
scattered by 5 cm along and 8 cm across the ground, ground angles within +-0.5 rad, pivots scattered around
their nominal places, wheel radii 5 to 15 cm; body loads of 20 to 150 N with a push of up to 40 % of it and a
moment of up to 5 % of it times 1 m; friction 0.2 to 1.0 and saturation torques of 20 to 100 % of half the
load times the radius, drawn per wheel.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from rover_model.distribution import torque_distribution
from rover_model.planar import PlanarSide, planar_response, planar_response_one


def random_problems(rng: np.random.Generator, n: int):
    """``n`` random sides with loads, friction and saturation torques (see the module docstring)."""
    x = np.array([-0.4, 0.0, 0.3]) + rng.uniform(-0.05, 0.05, (n, 3))
    z = rng.uniform(-0.08, 0.08, (n, 3))
    q = np.stack([rng.uniform(0.08, 0.22, n), rng.uniform(0.1, 0.2, n) + z[:, 1:].mean(1)], -1)
    pr = np.stack([rng.uniform(-0.2, 0.1, n), rng.uniform(0.2, 0.3, n) + z.mean(1)], -1)
    r = rng.uniform(0.05, 0.15, n)
    side = PlanarSide(np.stack([x, z], -1), rng.uniform(-0.5, 0.5, (n, 3)), q, pr, r)
    fz = rng.uniform(-150.0, -20.0, n)
    fx = rng.uniform(-0.4, 0.4, n) * -fz
    my = rng.uniform(-0.05, 0.05, n) * -fz
    mu = rng.uniform(0.2, 1.0, (n, 3))
    tau = rng.uniform(0.2, 1.0, (n, 3)) * (-fz * r * 0.5)[:, None]
    return side, fx, fz, my, mu, tau


def _timed(function, *args, repeat: int = 2, **kwargs):
    best, out = np.inf, None
    for _ in range(repeat):
        start = time.perf_counter()
        out = function(*args, **kwargs)
        best = min(best, time.perf_counter() - start)
    return best, out


#: Time budget of the ``power`` objective on :data:`TARGET_SIDES` sides, s (one core).
TARGET_TIME_S = 0.4
#: Sides of the budgeted run: 30,000 rover poses, two sides each.
TARGET_SIDES = 60000


def run(n_sides: int = 30000, seed: int = 1, n_response: int = 10000, repeat: int = 2,
        target_sides: int = TARGET_SIDES) -> dict:
    """Run the benchmark; returns the figures printed by :func:`main` (times in s, fractions in [0, 1]).

    ``target_sides`` random sides (other draws of the same seed) are distributed with the ``power``
    objective for the budgeted time ``time_power_target_s``; ``power_target_ratio`` is that time over
    :data:`TARGET_TIME_S` scaled to :data:`TARGET_SIDES` sides (at most 1 meets the budget).
    """
    rng = np.random.default_rng(seed)
    side, fx, fz, my, mu, tau = random_problems(rng, n_sides)
    out = {"sides": n_sides}
    results = {}
    for objective in ("power", "traction", "thesis"):
        out[f"time_{objective}_s"], results[objective] = _timed(
            torque_distribution, side, fx, fz, my, mu=mu, tau_sat_nm=tau, objective=objective, repeat=repeat)
    best, thesis = results["power"], results["thesis"]
    feasible = best.feasible
    out["feasible_fraction"] = float(feasible.mean())
    out["singular"] = int(best.singular.sum())
    produced = np.isfinite(thesis.power_value)
    claims_none = feasible & ~produced
    returns_infeasible = feasible & produced & ~thesis.feasible
    valid = feasible & produced & thesis.feasible
    excess = (thesis.power_value[valid] - best.power_value[valid]) / best.power_value[valid]
    suboptimal = excess > 1e-9
    n_feasible = max(int(feasible.sum()), 1)
    out["thesis_suboptimal_fraction"] = float(suboptimal.sum() / n_feasible)
    out["thesis_median_excess"] = float(np.median(excess[suboptimal])) if suboptimal.any() else 0.0
    out["thesis_max_excess"] = float(excess.max()) if excess.size else 0.0
    out["thesis_wrongly_infeasible_fraction"] = float(claims_none.sum() / n_feasible)
    out["thesis_violating_point_fraction"] = float(returns_infeasible.sum() / n_feasible)
    out["thesis_never_better"] = bool(np.all(excess >= -1e-9))
    # Planar response (4.2) to random torques of up to a third of the load times the radius, 10,000 sides.
    k = min(n_response, n_sides)
    sub = side.select(slice(0, k))
    torques = rng.uniform(-1, 1, (k, 3)) * (0.4 * -fz[:k] * sub.wheel_radius_m / 3)[:, None]
    out["response_sides"] = k
    out["time_response_s"], response = _timed(planar_response, sub, torques, fz[:k], my[:k], mu_static=0.6,
                                              mu_dynamic=0.5, repeat=repeat)
    out["response_consistent_fraction"] = float(response.consistent.mean())
    # The scalar path on the same sides, one call per side: cold, then warm-started with the answer as hint.
    args = [(sub.contact_points_m[j].tolist(), sub.contact_angles_rad[j].tolist(), sub.bogie_pivot_m[j].tolist(),
             sub.rocker_pivot_m[j].tolist(), float(sub.wheel_radius_m[j]), torques[j].tolist(), float(fz[j]),
             float(my[j])) for j in range(k)]
    hints = response.wheel_states.tolist()

    def scalar_path(use_hints):
        return [planar_response_one(*a, 0.6, 0.5, hint=h if use_hints else None) for a, h in zip(args, hints)]

    out["time_response_one_cold_s"], cold = _timed(scalar_path, False, repeat=repeat)
    out["time_response_one_warm_s"], warm = _timed(scalar_path, True, repeat=repeat)
    out["response_one_agrees"] = bool(
        np.array_equal([o.wheel_states for o in cold], response.wheel_states)
        and np.array_equal([o.wheel_states for o in warm], response.wheel_states)
        and np.allclose([o.normal_forces_n for o in cold], response.normal_forces_n, rtol=1e-9,
                        atol=1e-9 * np.abs(fz[:k]).max()))
    one = sub.select(0)
    out["time_response_single_s"], _ = _timed(lambda: [planar_response(one, torques[0], fz[0], my[0], mu_static=0.6,
                                                                       mu_dynamic=0.5) for _ in range(200)],
                                              repeat=repeat)
    out["time_response_single_s"] /= 200
    out["response_all_stick_fraction"] = float(np.all(response.wheel_states == 0, axis=-1).mean())
    # The budgeted run: power objective on target_sides sides.
    side, fx, fz, my, mu, tau = random_problems(rng, target_sides)
    out["target_sides"] = target_sides
    out["time_power_target_s"], target = _timed(torque_distribution, side, fx, fz, my, mu=mu, tau_sat_nm=tau,
                                                objective="power", repeat=max(repeat, 3))
    out["power_target_ratio"] = out["time_power_target_s"] * (TARGET_SIDES / target_sides) / TARGET_TIME_S
    out["target_feasible_fraction"] = float(target.feasible.mean())
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sides", type=int, default=30000, help="number of random sides (default 30000)")
    parser.add_argument("--seed", type=int, default=1, help="random seed (default 1)")
    parser.add_argument("--target-sides", type=int, default=TARGET_SIDES,
                        help=f"sides of the budgeted power run (default {TARGET_SIDES})")
    args = parser.parse_args(argv)
    r = run(args.sides, args.seed, target_sides=args.target_sides)
    n = r["sides"]
    print(f"torque distribution, {n} random sides ({100 * r['feasible_fraction']:.1f} % feasible, "
          f"{r['singular']} singular):")
    for objective in ("power", "traction", "thesis"):
        t = r[f"time_{objective}_s"]
        print(f"  {objective:<9s} {t:8.3f} s  ({1e6 * t / n:6.1f} us per side)")
    print("thesis heuristic (3.4.2) against the exact power optimum, over the feasible sides:")
    print(f"  suboptimal:                       {100 * r['thesis_suboptimal_fraction']:.2f} %")
    print(f"  relative excess power, median:    {100 * r['thesis_median_excess']:.3f} % (of the suboptimal)")
    print(f"  relative excess power, maximum:   {100 * r['thesis_max_excess']:.3f} %")
    print(f"  wrongly reports no solution:      {100 * r['thesis_wrongly_infeasible_fraction']:.2f} %")
    print(f"  returns a point violating 3-1:    {100 * r['thesis_violating_point_fraction']:.2f} %")
    k = r["response_sides"]
    print(f"planar response (4.2), {k} sides: {r['time_response_s']:.3f} s "
          f"({1e6 * r['time_response_s'] / k:.1f} us per side; {100 * r['response_consistent_fraction']:.2f} % "
          f"consistent, {100 * r['response_all_stick_fraction']:.1f} % all wheels sticking)")
    print(f"  scalar path (planar_response_one), per side: {1e6 * r['time_response_one_cold_s'] / k:.1f} us cold, "
          f"{1e6 * r['time_response_one_warm_s'] / k:.1f} us warm (hint = answer); planar_response on one side "
          f"{1e6 * r['time_response_single_s']:.0f} us; same answers: {r['response_one_agrees']}")
    m, t = r["target_sides"], r["time_power_target_s"]
    print(f"power objective, {m} sides ({m // 2} poses x 2 sides, {100 * r['target_feasible_fraction']:.1f} % "
          f"feasible): {t:.3f} s ({1e6 * t / m:.1f} us per side), {r['power_target_ratio']:.2f} x the "
          f"{TARGET_TIME_S} s budget for {TARGET_SIDES} sides")
    return 0


if __name__ == "__main__":
    sys.exit(main())
