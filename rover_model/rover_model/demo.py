"""``posture_demo``: drive the rover along a named course or across a terrain file; report its posture and stability.

For each position along the path the inverse kinematics (thesis 2.4) gives the full 3-D posture and the stability
margins (3.5.1) are evaluated from the centre of mass of the whole rover. The command prints progress, a table of
the path's extremes and, on request, writes every sample to CSV or JSON. No ROS is needed.

Examples
--------
``posture_demo`` (the lab rover on the step-then-slope course of figures 4-12 / 5-7),
``posture_demo --terrain mars --heading-deg 90 --start 1.0 0.3``,
``posture_demo --terrain rough --geometry lsr1 --contact plane --csv path.csv``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from rover_model import terrain as terrain_mod
from rover_model import validation
from rover_model.courses import COURSE_NAMES, CourseMap, course, drive_across
from rover_model.errors import GeometryError, RoverModelError
from rover_model.geometry import PRESETS, RoverGeometry, load_geometry
from rover_model.kinematics import PostureStatus, solve_posture_batch
from rover_model.stability import stability_margin


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="posture_demo",
        description="Drive a rocker-bogie rover straight across a terrain; print its 3-D posture (thesis 2.4) and "
                    "stability margins (3.5.1) along the way.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--terrain", default=COURSE_NAMES[0],
                   help=f"a named course ({', '.join(COURSE_NAMES)}) or a terrain file (.npz .npy .csv .yaml)")
    p.add_argument("--terrain-spacing-m", type=float, default=None,
                   help="grid spacing for .npy/.csv terrain files without one, m")
    p.add_argument("--geometry", default="fsrl",
                   help=f"geometry preset ({', '.join(sorted(PRESETS))}) or a ROS 2 parameter file (.yaml)")
    p.add_argument("--contact", choices=("exact", "plane"), default="exact",
                   help="wheel-ground contact model: exact facets, or the thesis's single local plane")
    p.add_argument("--start", type=float, nargs=2, metavar=("X_M", "Y_M"), default=None,
                   help="start position of the right middle wheel, m (default: the course's start)")
    p.add_argument("--heading-deg", type=float, default=None, help="heading, degrees from +x (default: the course's)")
    p.add_argument("--distance-m", type=float, default=None, help="distance to drive, m (default: the course's path)")
    p.add_argument("--step-m", type=float, default=0.005, help="distance between samples, m")
    p.add_argument("--seed", type=int, default=0, help="seed of the rough terrain")
    p.add_argument("--csv", type=Path, default=None, help="write every sample to this CSV file")
    p.add_argument("--json", type=Path, default=None, help="write the summary and samples to this JSON file")
    p.add_argument("--quiet", action="store_true", help="print the summary only")
    return p


def _load_geometry(spec: str) -> RoverGeometry:
    try:
        return load_geometry(spec)
    except GeometryError as error:
        raise RoverModelError(f"--geometry: {error}") from None


def course_drive(terrain: str, geometry: RoverGeometry, *, seed: int = 0,
                 terrain_spacing_m: float | None = None) -> CourseMap:
    """The drive of ``--terrain``: a named course's, or :func:`rover_model.courses.drive_across` a terrain file."""
    if terrain in COURSE_NAMES:
        return course(terrain).build(geometry, seed=seed)
    return drive_across(terrain_mod.from_file(terrain, spacing_m=terrain_spacing_m), geometry)


def run(args: argparse.Namespace) -> dict:
    """Run the demo; returns the summary dictionary."""
    geometry = _load_geometry(args.geometry)
    drive = course_drive(args.terrain, geometry, seed=args.seed, terrain_spacing_m=args.terrain_spacing_m)
    terrain = drive.terrain
    start = (drive.start_x_m, drive.start_y_m) if args.start is None else tuple(args.start)
    heading = drive.heading_rad if args.heading_deg is None else math.radians(args.heading_deg)
    length = drive.path_length_m if args.distance_m is None else args.distance_m
    step_m = validation.positive(args.step_m, "--step-m", unit="m")
    length = validation.positive(length, "the distance to drive", unit="m")
    s = np.arange(0.0, length + 1e-12, step_m)
    x = start[0] + s * math.cos(heading)
    y = start[1] + s * math.sin(heading)
    say = (lambda *a: None) if args.quiet else (lambda *a: print(*a, flush=True))
    say(f"posture_demo: {geometry.name} rover on {terrain.name}, {len(s)} poses over {length:.3f} m, "
        f"heading {math.degrees(heading):.1f} deg, contact '{args.contact}'")
    t0 = time.perf_counter()
    chunks = max(1, min(20, len(s) // 200))
    parts = []
    for k, idx in enumerate(np.array_split(np.arange(len(s)), chunks)):
        parts.append(solve_posture_batch(terrain, geometry, x[idx], y[idx], np.full(idx.size, heading),
                                         contact=args.contact))
        say(f"  solved {idx[-1] + 1:>6d}/{len(s)} poses ({100.0 * (idx[-1] + 1) / len(s):5.1f} %)")
    elapsed = time.perf_counter() - t0
    fields = {name: np.concatenate([getattr(p, name) for p in parts]) for name in (
        "status", "roll_rad", "pitch_rad", "suspension_angles_rad", "wheel_centers_m", "residual_m")}
    ok = fields["status"] == PostureStatus.OK
    stab = np.full(len(s), np.nan)
    fa = np.full(len(s), np.nan)
    for p, idx in zip(parts, np.array_split(np.arange(len(s)), chunks)):
        if p.ok.any():
            m = stability_margin(p, geometry)
            stab[idx] = np.where(p.ok, m.support_margin, np.nan)
            fa[idx] = np.where(p.ok, m.force_angle_margin, np.nan)
    first_fail = int(np.argmin(ok)) if not ok.all() else None
    summary = {
        "geometry": geometry.name, "terrain": terrain.name, "contact": args.contact, "poses": int(len(s)),
        "solved": int(ok.sum()), "distance_m": float(length), "solve_time_s": elapsed,
        "time_per_pose_us": elapsed / len(s) * 1e6,
        "first_unsolved_at_m": None if first_fail is None else float(s[first_fail]),
        "first_unsolved_reason": None if first_fail is None else PostureStatus(
            int(fields["status"][first_fail])).name,
    }
    if ok.any():
        summary.update({
            "max_abs_roll_deg": float(np.degrees(np.nanmax(np.abs(fields["roll_rad"][ok])))),
            "max_abs_pitch_deg": float(np.degrees(np.nanmax(np.abs(fields["pitch_rad"][ok])))),
            "max_abs_suspension_deg": float(np.degrees(np.nanmax(np.abs(fields["suspension_angles_rad"][ok])))),
            "min_support_margin": float(np.nanmin(stab[ok])),
            "min_support_margin_at_m": float(s[ok][np.nanargmin(stab[ok])]),
            "min_force_angle_margin": float(np.nanmin(fa[ok])),
            "max_residual_m": float(np.nanmax(fields["residual_m"][ok])),
        })
    print(f"posture_demo summary ({geometry.name} on {terrain.name}):")
    for key, value in summary.items():
        print(f"  {key:28s} {value:.6g}" if isinstance(value, float) else f"  {key:28s} {value}")
    if args.csv is not None:
        header = "s_m,x_m,y_m,status,roll_deg,pitch_deg,support_margin,force_angle_margin,residual_m"
        rows = np.column_stack([s, x, y, fields["status"], np.degrees(fields["roll_rad"]),
                                np.degrees(fields["pitch_rad"]), stab, fa, fields["residual_m"]])
        np.savetxt(args.csv, rows, delimiter=",", header=header, comments="", fmt="%.9g")
        print(f"  wrote {len(s)} samples to {args.csv}")
    if args.json is not None:
        doc = {"summary": summary, "samples": {
            "s_m": s.tolist(), "status": fields["status"].tolist(),
            "roll_rad": np.where(ok, fields["roll_rad"], None).tolist(),
            "pitch_rad": np.where(ok, fields["pitch_rad"], None).tolist(),
            "support_margin": np.where(ok, stab, None).tolist()}}
        args.json.write_text(json.dumps(doc, indent=1))
        print(f"  wrote the summary and samples to {args.json}")
    return summary


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``posture_demo``; returns the process exit code."""
    args = _parser().parse_args(argv)
    try:
        run(args)
    except RoverModelError as exc:
        print(f"posture_demo: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("posture_demo: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
