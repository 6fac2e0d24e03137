"""What the integrator tolerance buys in the leg's co-simulation.

    python benchmarks/cosim_tolerance.py [--reducer ddr] [--scenarios squat,swing,drop]
        [--tols 1e-5,1e-4,1e-3] [--reference 1e-7] [--duration 1] [--json]

The reducer's native FMU (built here with the knee's link inertia as
J_load) on the leg's knee, interface coupling at the scenario's H, run at
each tolerance of ``--tols`` and at ``--reference``. Against the reference
run it prints the speed, the largest knee-angle difference, and the
statistics a joint study reads: the knee torque's RMS and peak, and the TE's
RMS and p-p (relative differences). Sample-by-sample torque differences are
not among them: where the meshes rattle, the impacts' instants move with any
change of the step sequence, the reference's own included.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile

import numpy as np

from joint_demo.master import link_inertias, run
from reducer_fmu import reducers
from reducer_fmu.fmu.native import build_native


def _floats(text: str, name: str) -> list:
    try:
        vals = [float(x) for x in text.split(",") if x]
    except ValueError:
        sys.exit(f"error: {name} = {text!r}; allowed: comma-separated numbers")
    if not vals or any(not 0 < v < 1e-2 for v in vals):
        sys.exit(f"error: {name} = {text!r}; allowed: tolerances in (0, 1e-2)")
    return vals


def stats(r) -> dict:
    tau, te = np.asarray(r.tau_knee), np.asarray(r.te)
    return {"tau_rms": float(np.sqrt(np.mean(tau ** 2))), "tau_max": float(np.abs(tau).max()),
            "te_rms": float(np.sqrt(np.mean(te ** 2))), "te_pp": float(np.ptp(te))}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--reducer", default="ddr")
    ap.add_argument("--scenarios", default="squat,swing,drop")
    ap.add_argument("--tols", default="1e-5,1e-4,1e-3")
    ap.add_argument("--reference", default="1e-7")
    ap.add_argument("--duration", type=float, default=1.0,
                    help="simulated seconds per run (at most the scenario's own length) [s]")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    try:
        spec = reducers.get(args.reducer)
    except KeyError as e:
        sys.exit(f"error: {e.args[0]}")
    tols, refs = _floats(args.tols, "--tols"), _floats(args.reference, "--reference")
    if len(refs) != 1:
        sys.exit(f"error: --reference = {args.reference!r}; allowed: one tolerance")
    ref_tol = refs[0]
    if not args.duration > 0:
        sys.exit(f"error: --duration {args.duration}; allowed: > 0 [s]")
    report = {"reducer": spec.fmu_name, "default_tol": spec.default_tol, "reference_tol": ref_tol, "scenarios": {}}
    scenarios = args.scenarios.split(",")
    try:
        inertias = {scen: link_inertias(scen)["knee"] for scen in scenarios}
    except FileNotFoundError as e:
        sys.exit(f"error: --scenarios: {e}")
    with tempfile.TemporaryDirectory(prefix="cosim_tolerance_") as tmp:
        for scen in scenarios:
            fmu = build_native(spec, f"{tmp}/{scen}", values={"J_load": inertias[scen]})
            print(f"{scen}: reference at tol {ref_tol:g} ...", file=sys.stderr)
            ref = run(scen, fmu=fmu, reducer={"tolerance": ref_tol}, duration=args.duration)
            s0, q0 = stats(ref), np.asarray(ref.q["knee"])
            rows = []
            for tol in tols:
                print(f"{scen}: tol {tol:g} ...", file=sys.stderr)
                r = run(scen, fmu=fmu, reducer={"tolerance": tol}, duration=args.duration)
                s = stats(r)
                rows.append({"tol": tol, "real_time_factor": r.real_time_factor,
                             "speedup_vs_default": None, "knee_angle_max_diff_rad":
                             float(np.abs(np.asarray(r.q["knee"]) - q0).max()),
                             **{f"{k}_rel_diff": s[k] / s0[k] - 1.0 for k in s}})
            base = next((x["real_time_factor"] for x in rows if x["tol"] == spec.default_tol), None)
            for x in rows:
                x["speedup_vs_default"] = x["real_time_factor"] / base if base else None
            report["scenarios"][scen] = {"duration_s": float(ref.t[-1] - ref.t[0]),
                                         "reference_real_time_factor": ref.real_time_factor, "rows": rows}
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    print(f"{spec.fmu_name} (native) on the leg's knee, against tol {ref_tol:g} (default tol {spec.default_tol:g})")
    print(f"{'scenario':<8} {'tol':>7} {'x RT':>6} {'÷ default':>9} {'knee dq max':>12} {'tau RMS':>8} "
          f"{'tau max':>8} {'TE RMS':>8} {'TE p-p':>8}")
    for scen, sc in report["scenarios"].items():
        for x in sc["rows"]:
            sp = f"{x['speedup_vs_default']:.2f}" if x["speedup_vs_default"] else "-"
            print(f"{scen:<8} {x['tol']:>7.0e} {x['real_time_factor']:>6.2f} {sp:>9} "
                  f"{x['knee_angle_max_diff_rad']:>10.1e} rad "
                  + " ".join(f"{100 * x[k + '_rel_diff']:>+7.2f}%" for k in ("tau_rms", "tau_max", "te_rms", "te_pp")))
    print("(differences against the reference run; x RT: simulated / wall time)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
