"""Co-simulation performance of the default squat scenario, ratios in one run.

    python benchmarks/bench_cosim.py [--json] [--scenario squat]

For each reducer FMU in build/: real-time factor (simulated / wall time) of
the co-simulation, and its wall time over the same scenario on MuJoCo only
with the ideal transmission (gear + armature). Targets: CompactReducer >= 10x
faster than real time, PlanetaryReducer >= 1x; overhead over MuJoCo-only
<= 10x for CompactReducer. Each case is run three times; the fastest counts.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from joint_demo.master import run

TARGETS = {"CompactReducer": {"rtf": 10.0, "overhead": 10.0}, "PlanetaryReducer": {"rtf": 1.0}}


def best(fn, repeat=3):
    runs = [fn() for _ in range(repeat)]
    return min(runs, key=lambda r: r.wall_s)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--scenario", default="squat")
    ap.add_argument("--build-dir", type=Path, default=Path("build"))
    args = ap.parse_args()
    fmus = sorted(args.build_dir.glob("*.fmu"))
    if not fmus:
        sys.exit(f"error: no FMUs in {args.build_dir}; run `reducer-fmu build` first")
    run(args.scenario, duration=0.2)                       # warm-up outside the timing
    ideal = best(lambda: run(args.scenario))
    report = {"scenario": args.scenario, "mujoco_only": {"wall_s": ideal.wall_s,
                                                         "real_time_factor": ideal.real_time_factor},
              "fmus": {}}
    for fmu in fmus:
        run(args.scenario, fmu=fmu, duration=0.2)
        r = best(lambda: run(args.scenario, fmu=fmu))
        report["fmus"][fmu.stem] = {"wall_s": r.wall_s, "real_time_factor": r.real_time_factor,
                                    "overhead_vs_mujoco_only": r.wall_s / ideal.wall_s, "H_s": r.H,
                                    "targets": TARGETS.get(fmu.stem, {})}
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print(f"{args.scenario}: MuJoCo only (ideal gear + armature) {ideal.wall_s:.3f} s wall, "
          f"{ideal.real_time_factor:.1f}x real time")
    for name, r in report["fmus"].items():
        tg = r["targets"]
        print(f"  {name}: {r['wall_s']:.3f} s wall at H = {r['H_s']:g} s, {r['real_time_factor']:.1f}x "
              f"faster than real time (target >= {tg.get('rtf', '-')}), "
              f"{r['overhead_vs_mujoco_only']:.1f}x the MuJoCo-only wall time "
              f"(target <= {tg.get('overhead', '-')})")


if __name__ == "__main__":
    main()
