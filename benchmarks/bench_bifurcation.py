"""Bifurcation-diagram cost of the DDR, and where its motion changes.

    python benchmarks/bench_bifurcation.py [--points 200] [--from 0.1] [--to 2.5] [--workers N]
        [--json] [--out build/report/bifurcation_ddr]

Runs ``reducer-fmu bifurcation ddr --mesh 12 --param speed`` as Dask tasks on
an embedded LocalCluster (every core by default) at the DDR's bench load
(200 N*m) and prints the wall time (target: 200 points within 10 minutes on
2 cores), the per-point cost (mean, median, slowest; by motion), the motion
found at each point, and the speed excitations where it changes. Writes the
diagram (PNG, CSV, JSON) into ``--out``.

The engine-vs-peer ratio of the DDR model (the engine against the fastest
scipy.integrate.solve_ivp method at matched accuracy, same equations) is
``python benchmarks/bench_planetary.py --reducer ddr``.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

import numpy as np

from reducer_fmu.analysis.sweep import Study, sweep, write_outputs

TARGET_S = 600.0


def transitions(points) -> list:
    """(Omega_before, Omega_after, motion_before, motion_after) where the motion class changes."""
    out = []
    for a, b in zip(points, points[1:]):
        if a.motion != b.motion:
            out.append((a.value, b.value, a.motion, b.motion))
    return out


def parse_sweep_args(argv, doc: str, *, points: int, to: float, out: str):
    """The options the DDR sweep scripts share; returns (args, Omega values)."""
    ap = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--points", type=int, default=points)
    ap.add_argument("--from", dest="from_", type=float, default=0.1)
    ap.add_argument("--to", type=float, default=to)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--out", type=Path, default=Path(out))
    args = ap.parse_args(argv)
    if args.points < 2:
        ap.error(f"--points {args.points} must be >= 2")
    return args, np.linspace(args.from_, args.to, args.points)


def main(argv=None):
    args, values = parse_sweep_args(argv, __doc__, points=200, to=2.5, out="build/report/bifurcation_ddr")
    study = Study("ddr", mesh="12")
    t0 = time.perf_counter()
    points = sweep(study, values, workers=args.workers, progress=True)
    wall = time.perf_counter() - t0
    files = write_outputs(points, study, args.out)
    cost = [p.wall_s for p in points]
    by_motion = {}
    for p in points:
        by_motion.setdefault(p.motion, []).append(p.wall_s)
    report = {
        "points": len(points), "workers": args.workers or os.cpu_count(), "wall_s": wall,
        "target_s": TARGET_S, "within_target": wall <= TARGET_S * len(points) / 200,
        "per_point_s": {"mean": statistics.mean(cost), "median": statistics.median(cost),
                        "max": max(cost)},
        "per_point_by_motion_s": {k: {"n": len(v), "mean": statistics.mean(v)} for k, v in by_motion.items()},
        "unsettled": [p.value for p in points if not p.settled],
        "transitions": transitions(points),
        "files": files,
    }
    if args.json:
        print(json.dumps(report, indent=1))
        return
    print(f"\nDDR mesh 12, Omega {args.from_:g}..{args.to:g}, {len(points)} points on "
          f"{report['workers']} workers: {wall:.0f} s wall "
          f"(target {TARGET_S * len(points) / 200:.0f} s for this many points: "
          f"{'met' if report['within_target'] else 'NOT met'})")
    pp = report["per_point_s"]
    print(f"per point (one worker): mean {pp['mean']:.1f} s, median {pp['median']:.1f} s, "
          f"slowest {pp['max']:.1f} s")
    for k, v in sorted(report["per_point_by_motion_s"].items()):
        print(f"  {k:10s}: {v['n']:4d} points, mean {v['mean']:.1f} s")
    if report["unsettled"]:
        print(f"not settled within the transient budget at Omega = "
              f"{', '.join(f'{v:.3f}' for v in report['unsettled'])}")
    print("motion changes (Omega before -> after):")
    for a, b, ma, mb in report["transitions"]:
        print(f"  {a:.4f} -> {b:.4f}: {ma} -> {mb}")
    for f in files:
        print(f"wrote {f}")


if __name__ == "__main__":
    main()
