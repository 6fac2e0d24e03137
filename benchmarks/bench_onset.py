"""The contact onset of a helix slope deviation (study parameter helix_slope)
against the hard contact, through the stiff reducers' native FMUs on the
leg's knee, ratios in one run.

    python benchmarks/bench_onset.py [--width 2e-6] [--scenario squat swing drop] [--json]

For each of the planetary, the DDR and the ring-plate and each scenario: the
co-simulation's real-time factor with helix_slope = 0 (the hard onset, the
default) and = WIDTH, their ratio, and what the onset changes in the result:
the largest knee-angle difference [rad], the knee torque's RMS difference
over its RMS, and the TE p-p change. A mesh whose force crosses zero every
mesh cycle switches law at each crossing; with the onset its force and
stiffness rise continuously from first contact, so the crossing needs no
location and no rejected step. Each case is run twice; the faster counts.
"""
from __future__ import annotations

import argparse
import json
import tempfile

import numpy as np

from joint_demo.master import link_inertias, run
from reducer_fmu import reducers
from reducer_fmu.fmu.native import build_native

REDUCERS = ("planetary", "ddr", "ringplate")


def best(fn, repeat=2):
    return min((fn() for _ in range(repeat)), key=lambda r: r.wall_s)


def compare(hard, soft) -> dict:
    dq = float(np.abs(soft.q["knee"] - hard.q["knee"]).max())
    rms = float(np.sqrt(np.mean(hard.tau_knee ** 2)))
    dtau = float(np.sqrt(np.mean((soft.tau_knee - hard.tau_knee) ** 2)))
    te_h, te_s = float(np.ptp(hard.te)), float(np.ptp(soft.te))
    return {"knee_angle_diff_rad": dq, "knee_torque_rms_diff_rel": dtau / rms if rms > 0 else 0.0,
            "te_pp_change_rel": (te_s - te_h) / te_h if te_h > 0 else 0.0}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--width", type=float, default=2e-6, help="helix_slope [m] of the onset runs (default 2e-6)")
    ap.add_argument("--scenario", nargs="+", default=["squat", "swing", "drop"])
    ap.add_argument("--reducer", nargs="+", default=list(REDUCERS), choices=REDUCERS)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    if not 0.0 < args.width <= 50e-6:
        ap.error(f"--width = {args.width!r} m must be in (0, 5e-05] (helix_slope's range)")
    tmp = tempfile.TemporaryDirectory(prefix="bench_onset_")
    report = {"width_m": args.width, "cases": {}}
    for scenario in args.scenario:
        J = link_inertias(scenario)["knee"]
        for name in args.reducer:
            spec = reducers.get(name)
            fmus = [build_native(spec, f"{tmp.name}/{name}_{scenario}_{k}", values={"J_load": J, "helix_slope": w})
                    for k, w in enumerate((0.0, args.width))]
            runs = []
            for fmu in fmus:
                run(scenario, fmu=fmu, duration=0.1)            # warm-up outside the timing
                runs.append(best(lambda: run(scenario, fmu=fmu)))
            hard, soft = runs
            row = {"rtf_hard": hard.real_time_factor, "rtf_onset": soft.real_time_factor,
                   "speedup": soft.real_time_factor / hard.real_time_factor, **compare(hard, soft)}
            report["cases"][f"{name} {scenario}"] = row
            if not args.json:
                print(f"{name:10s} {scenario:6s} hard {row['rtf_hard']:6.2f}x  onset {row['rtf_onset']:6.2f}x  "
                      f"({row['speedup']:.2f}x)  knee angle diff {row['knee_angle_diff_rad']:.2e} rad  "
                      f"knee torque rms diff {100 * row['knee_torque_rms_diff_rel']:.2f} %  "
                      f"TE p-p {100 * row['te_pp_change_rel']:+.1f} %", flush=True)
    if args.json:
        print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
