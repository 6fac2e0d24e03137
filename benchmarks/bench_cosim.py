"""Co-simulation performance of the default squat scenario, ratios in one run.

    python benchmarks/bench_cosim.py [--json] [--scenario squat|swing|drop]

For every registered reducer's FMU in build/, every reducer's native FMU
(C core, no Python in the FMU), built here with the knee's link inertia as
J_load (a native FMU's physical parameters are built in), and every reducer
through the MuJoCo actuator plugin on the knee (MuJoCo's timestep = H, the
same interface coupling stepped by MuJoCo): real-time factor (simulated /
wall time) of the co-simulation
(interface coupling at the scenario's H, as `reducer-fmu demo` runs it), and
its wall time over the same scenario on MuJoCo only with the ideal
transmission (gear = ratio, armature = the reducer's reflected inertia from
its contract). Targets: CompactReducer >= 10x faster than real time,
PlanetaryReducer >= 1x; overhead over MuJoCo-only <= 10x for CompactReducer.
Each case is run three times; the fastest counts.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from reducer_fmu.fmu.host import ReducerFMU
from joint_demo.master import link_inertias, run
from joint_demo.study import study_fmus
from reducer_fmu import reducers
from reducer_fmu.fmu.native import build_native
from reducer_fmu.mujoco import contract as plugin_contract, model_file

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
    fmus = [(f.stem, f.stem, {"fmu": f}) for f in study_fmus(args.build_dir)]
    if not fmus:
        sys.exit(f"error: no reducer FMUs in {args.build_dir}; run `reducer-fmu build` first")
    tmp = tempfile.TemporaryDirectory(prefix="bench_cosim_native_")
    J_knee = link_inertias(args.scenario)["knee"]
    for spec in reducers.all_specs():
        fmus.append((f"{spec.fmu_name} (native)", spec.fmu_name,
                     {"fmu": build_native(spec, tmp.name, values={"J_load": J_knee})}))
    for spec in reducers.all_specs():
        fmus.append((f"{spec.fmu_name} (plugin)", spec.fmu_name, {"plugin": spec.name}))
    report = {"scenario": args.scenario, "fmus": {}}
    for label, name, host in fmus:
        if "fmu" in host:
            probe = ReducerFMU(host["fmu"], params={"load_mode": 1})
            c = probe.contract()
            probe.close()
        else:
            c = plugin_contract(model_file(host["plugin"])[0])
        kw = {"ratio": c["ratio"], "armature": c["input_inertia"] + c["flange_inertia"]}
        run(args.scenario, duration=0.2, **kw)             # warm-up outside the timing
        ideal = best(lambda: run(args.scenario, **kw))
        run(args.scenario, duration=0.2, **host)
        r = best(lambda: run(args.scenario, **host))
        report["fmus"][label] = {"wall_s": r.wall_s, "real_time_factor": r.real_time_factor,
                                 "mujoco_only_wall_s": ideal.wall_s,
                                 "overhead_vs_mujoco_only": r.wall_s / ideal.wall_s, "H_s": r.H,
                                 "coupling": r.advisor["coupling"] if r.advisor else "interface",
                                 "targets": TARGETS.get(name, {})}
    tmp.cleanup()
    if args.json:
        print(json.dumps(report, indent=2))
        return
    for name, r in report["fmus"].items():
        tg = r["targets"]
        print(f"{args.scenario}, {name}: {r['wall_s']:.3f} s wall at H = {r['H_s']:g} s "
              f"({r['coupling']} coupling), {r['real_time_factor']:.2f}x faster than real time "
              f"(target >= {tg.get('rtf', '-')}); MuJoCo alone with the ideal transmission "
              f"{r['mujoco_only_wall_s']:.3f} s, so {r['overhead_vs_mujoco_only']:.1f}x its wall time "
              f"(target <= {tg.get('overhead', '-')})")


if __name__ == "__main__":
    main()
