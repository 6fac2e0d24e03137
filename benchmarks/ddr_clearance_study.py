"""DDR bearing clearance 1 um against 10 um (the source's two cases), and the
period-1 check above 10 000 r/min.

    python benchmarks/ddr_clearance_study.py [--points 25] [--from 0.1] [--to 1.5] [--workers N]
        [--json] [--out build/report/ddr_clearance]

For each clearance: a bifurcation sweep of mesh 12 over the dimensionless
speed excitation (Dask tasks, as ``reducer-fmu bifurcation``) at the bench
load, reporting where chaos starts (first point classed chaotic), the mean
over the sweep of the main spectral amplitude of the mesh displacement and
of its peak-to-peak (the dynamic transmission error along mesh 12's normal),
each in units of the half backlash, and the same at each speed side by side.
The source reports that clearance makes chaos start earlier and raises both.
Then one point at 12 000 r/min input with the preset clearance: the source
finds a stable period-1 motion above about 10 000 r/min.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from bench_bifurcation import parse_sweep_args  # noqa: E402

from reducer_fmu.analysis.sweep import RPM, Study, point, scaling, sweep, write_outputs  # noqa: E402

CLEARANCES = (1e-6, 1e-5)     # source: the two cases of bearing radial clearance [m]


def onset(points):
    for p in points:
        if p.motion == "chaotic":
            return p.value
    return None


def main(argv=None):
    args, values = parse_sweep_args(argv, __doc__, points=25, to=1.5, out="build/report/ddr_clearance")
    report = {"omega": values.tolist(), "cases": {}}
    for c in CLEARANCES:
        study = Study("ddr", mesh="12", values=(("clearance", c),))
        pts = sweep(study, values, workers=args.workers, progress=True)
        files = write_outputs(pts, study, args.out / f"clearance_{c * 1e6:g}um")
        report["cases"][f"{c * 1e6:g} um"] = {
            "chaos_onset_omega": onset(pts),
            "motions": [p.motion for p in pts],
            "main_amplitude": [p.main_amplitude for p in pts],
            "x_pp": [p.x_pp for p in pts],
            "mean_main_amplitude": float(np.mean([p.main_amplitude for p in pts])),
            "mean_x_pp": float(np.mean([p.x_pp for p in pts])),
            "files": files,
        }
    sc = scaling("ddr", "12")
    w = 12000 * RPM
    hi = point(Study("ddr", mesh="12"), sc.omega(w))
    report["12000_rpm"] = {"omega": sc.omega(w), "motion": hi.motion, "distinct": hi.distinct,
                           "settled": hi.settled}
    if args.json:
        print(json.dumps(report, indent=1))
        return
    a, b = (report["cases"][f"{c * 1e6:g} um"] for c in CLEARANCES)
    print(f"\nDDR mesh 12, bench load, Omega {args.from_:g}..{args.to:g} ({args.points} points)")
    print(f"{'':28s} {'1 um':>10} {'10 um':>10}")
    fmt = lambda v: "none" if v is None else f"{v:.3f}"   # noqa: E731
    print(f"{'chaos starts at Omega':28s} {fmt(a['chaos_onset_omega']):>10} {fmt(b['chaos_onset_omega']):>10}")
    print(f"{'mean main amplitude [b]':28s} {a['mean_main_amplitude']:10.4f} {b['mean_main_amplitude']:10.4f}")
    print(f"{'mean TE p-p along mesh [b]':28s} {a['mean_x_pp']:10.4f} {b['mean_x_pp']:10.4f}")
    print(f"\n{'Omega':>7} {'motion 1 um':>12} {'10 um':>12} {'amp 1':>8} {'amp 10':>8} {'pp 1':>7} {'pp 10':>7}")
    for i, om in enumerate(values):
        print(f"{om:7.3f} {a['motions'][i]:>12} {b['motions'][i]:>12} {a['main_amplitude'][i]:8.4f} "
              f"{b['main_amplitude'][i]:8.4f} {a['x_pp'][i]:7.3f} {b['x_pp'][i]:7.3f}")
    h = report["12000_rpm"]
    print(f"\n12 000 r/min input (Omega = {h['omega']:.3f}): {h['motion']}, {h['distinct']} distinct "
          f"section points{'' if h['settled'] else ' (not settled)'}")
    print(f"written under {args.out}")


if __name__ == "__main__":
    main()
