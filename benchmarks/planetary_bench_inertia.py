"""PlanetaryReducer on its bench: how the bench's load inertia J_load, which
Lin et al. (2025) do not give, moves the model's load mode and with it the
calibration's held-out prediction (docs/calibration.md).

    python benchmarks/planetary_bench_inertia.py [--fit eccentric|damped] [--j-load 0.03 0.05 ...] [--plot DIR]
        [--scheduler ADDRESS] [--json]

The other parameters are those of a fit in docs/calibration.md (housing
sections 0.8 and 1.2 kg, crowned suns taken at each load, the stage-1 sun's
run-out): ``--fit eccentric`` (the default), with an ideal brake, or
``--fit damped``, with the bench's load machine damping the load mode
(bench_damping). For each J_load [kg*m^2] the script prints:
- the bench layout's lowest mode (input held by the speed source, the load
  inertia on the reducer's torsional stiffness) and its modal damping ratio
  (engine.modes.damping_ratios);
- the mesh line nearest to it at 1000 rpm (harmonics 1-6 of either
  stage's mesh frequency f_m1, f_m2) and their ratio;
- the housing p-p (housing2.ax, as the calibration predicts it) at the
  bench's 16 loaded conditions, as relative errors against Table 6;
- the RMS relative residual over the conditions the fit uses (500 and
  1500 rpm) and the mean |error| over the held-out ones (1000 and 2000 rpm).
The 0 N*m rows are left out: there the meshes rattle in their backlash and
the prediction is rough (calibrate flags them).

``--plot DIR`` adds a run-up: the housing p-p over 400-2200 rpm in steps of
``--plot-step`` (50 rpm) at ``--plot-load`` (50 N*m) for each J_load, with
the bench's points at that load, beside a Campbell diagram of the load modes
and the mesh orders (DIR/bench_inertia_run_up_FIT.png). That is what the model
says between the measured speeds.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from reducer_fmu import reducers
from reducer_fmu.analysis.calibrate import Bench, Condition, predict, read_conditions
from reducer_fmu.analysis.tasks import dask_client
from reducer_fmu.engine.modes import damping_ratios, modes

DATA = "fmu_src/reducer_fmu/data/lin2025_housing_pp.csv"
# zeta_windup 0: on the bench the windup damper is bench_damping's own law, so the fits
# hold it at 0 and bench_damping carries that path's damping (docs/calibration.md)
HELD = {"m_housing1": 0.8, "m_housing2": 1.2, "te_amp": 0.0, "zeta_windup": 0.0}
FITS = {    # docs/calibration.md
    "eccentric": {"zeta_mesh": 0.0791, "zeta_mount": 1.09, "lead_crown_s1": 0.950e-6, "lead_crown_s2": 0.280e-6,
                  "ecc_sun1": 1.50e-6},
    "damped": {"zeta_mesh": 0.0622, "zeta_mount": 1.176, "lead_crown_s1": 1.123e-6, "lead_crown_s2": 0.280e-6,
               "ecc_sun1": 1.516e-6, "bench_damping": 25.58},
}
FIT_SPEEDS, HELD_SPEEDS = (500.0, 1500.0), (1000.0, 2000.0)
BENCH = Bench("planetary", "housing2.ax", values=tuple(sorted(HELD.items())), at_load=("mg_torque_ref",))


def load_mode(fitted: dict, j_load: float) -> tuple:
    """(frequency [Hz], damping ratio) of the bench layout's lowest mode at
    the fitted values, the modified meshes taken at 50 N*m."""
    spec = reducers.get("planetary")
    m = spec.build({**HELD, **fitted, "mg_torque_ref": 50.0, "J_load": j_load, "drive_mode": 1, "load_mode": 1})
    md = modes(m)
    k = int(np.flatnonzero(md.frequencies_hz > 0)[0])
    return float(md.frequencies_hz[k]), damping_ratios(m, md)[k]


def mesh_lines() -> dict:
    """Harmonics 1-6 of both stages' mesh frequencies, label -> Hz per input
    rpm, from the planetary's declared excitation orders (per input revolution)."""
    orders = reducers.get("planetary").build({}).excitation_orders
    return {f"{h} f_m{k}": h * orders[f"stage-{k} mesh"] / 60.0 for k in (1, 2) for h in range(1, 7)}


def nearest_line(f_hz: float, speed_rpm: float) -> tuple:
    """(name, frequency [Hz]) of the mesh harmonic nearest to f_hz at ``speed_rpm``."""
    return min(((lab, hz * speed_rpm) for lab, hz in mesh_lines().items()), key=lambda ln: abs(ln[1] - f_hz))


def predict_all(client, fitted: dict, conditions) -> list:
    """The housing p-p of each condition with ``fitted``, as Dask tasks."""
    return client.gather([client.submit(predict, BENCH, fitted, c, pure=False) for c in conditions])


def study(base: dict, j_loads, conditions, client) -> list:
    out = []
    for j in j_loads:
        f, zeta = load_mode(base, j)
        pred = predict_all(client, {**base, "J_load": j}, conditions)
        rows = [{"speed_rpm": c.speed_rpm, "load_Nm": c.load_nm, "measured": c.measured, "predicted": p,
                 "rel_error": (p - c.measured) / c.measured} for c, p in zip(conditions, pred)]
        fit_r = [r["rel_error"] for r in rows if r["speed_rpm"] in FIT_SPEEDS]
        held_r = [r["rel_error"] for r in rows if r["speed_rpm"] in HELD_SPEEDS]
        line, f_line = nearest_line(f, 1000.0)
        out.append({"J_load": j, "mode_hz": f, "mode_zeta": zeta, "line_1000rpm": line, "line_hz": f_line,
                    "fit_rms_rel": float(np.sqrt(np.mean(np.square(fit_r)))),
                    "held_out_mean_abs_rel": float(np.mean(np.abs(held_r))), "rows": rows})
        print(f"  J_load {j:g} kg*m^2 done", file=sys.stderr, flush=True)
    return out


def run_up(base: dict, j_loads, load_nm, speeds, client) -> dict:
    """Housing p-p over ``speeds`` [rpm] at ``load_nm`` for each J_load."""
    out = {}
    for j in j_loads:
        out[j] = predict_all(client, {**base, "J_load": j}, [Condition(float(v), load_nm, 1.0) for v in speeds])
        print(f"  run-up at J_load {j:g} kg*m^2 done", file=sys.stderr, flush=True)
    return out


def plot(fit: str, res, conditions, load_nm, speeds, pp, out_dir):
    from reducer_fmu.analysis.plots import run_up_plot
    label = {r["J_load"]: f"J_load {r['J_load']:g}" for r in res}
    return run_up_plot(
        Path(out_dir) / f"bench_inertia_run_up_{fit}.png", speeds_rpm=speeds,
        curves={label[j]: v for j, v in pp.items()},
        measured=[(c.speed_rpm, c.measured) for c in conditions if c.load_nm == load_nm],
        modes_hz={label[r["J_load"]]: r["mode_hz"] for r in res}, orders=mesh_lines(),
        title=f"PlanetaryReducer on its bench, the {fit} fit's values, {load_nm:g} N*m: housing2.ax p-p "
              "against Lin et al. (2025) Table 6, for each bench load inertia [kg*m^2]",
        ylabel="housing2.ax p-p [m/s^2]")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--j-load", type=float, nargs="+", default=[0.03, 0.04, 0.05, 0.06, 0.07, 0.08, 0.1, 0.15],
                    help="bench load inertias [kg*m^2] (> 0)")
    ap.add_argument("--fit", choices=sorted(FITS), default="eccentric",
                    help="whose values: the eccentric fit (ideal brake) or the damped one (bench_damping)")
    ap.add_argument("--plot", type=Path, default=None, metavar="DIR", help="folder for the run-up plot")
    ap.add_argument("--plot-load", type=float, default=50.0, help="brake torque of the run-up [N*m]: a Table 6 "
                    "load (30, 50, 80, 100)")
    ap.add_argument("--plot-step", type=float, default=50.0, help="speed step of the run-up [rpm] (> 0)")
    ap.add_argument("--scheduler", default=None, help="Dask scheduler address (default: a LocalCluster)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    for j in args.j_load:
        if not (math.isfinite(j) and j > 0):
            ap.error(f"--j-load {j!r} must be a finite number > 0 kg*m^2")
    conditions = [c for c in read_conditions(DATA, "accel_pp_m_s2") if c.load_nm > 0]
    loads = sorted({c.load_nm for c in conditions})
    if args.plot and args.plot_load not in loads:
        ap.error(f"--plot-load {args.plot_load!r}: must be one of the bench's loads "
                 f"{', '.join(f'{v:g}' for v in loads)} N*m")
    if not (math.isfinite(args.plot_step) and args.plot_step > 0):
        ap.error(f"--plot-step {args.plot_step!r} must be a finite number > 0 rpm")
    print(f"running {len(conditions)} loaded bench conditions for each of {len(args.j_load)} J_load values ...",
          file=sys.stderr, flush=True)
    png = None
    with dask_client(args.scheduler, None) as client:
        base = FITS[args.fit]
        res = study(base, args.j_load, conditions, client)
        if args.plot:
            speeds = np.arange(400.0, 2200.0 + 1e-9, args.plot_step)
            print(f"run-up: {len(speeds)} speeds at {args.plot_load:g} N*m for each J_load ...", file=sys.stderr,
                  flush=True)
            png = plot(args.fit, res, conditions, args.plot_load, speeds,
                       run_up(base, args.j_load, args.plot_load, speeds, client), args.plot)
    if args.json:
        print(json.dumps({"j_loads": res, "run_up_png": png and str(png)}, indent=2))
        return 0
    print(f"PlanetaryReducer, the {args.fit} fit's values; housing2.ax p-p against Lin et al. (2025) Table 6")
    print(f"{'J_load':>8} {'load mode':>10} {'zeta':>6} {'nearest line at 1000 rpm':>25} {'fit RMS':>8} "
          f"{'held-out':>9}   1000 rpm errors at 30/50/80/100 N*m")
    for r in res:
        e1000 = " ".join(f"{100 * q['rel_error']:+5.0f}" for q in r["rows"] if q["speed_rpm"] == 1000.0)
        near = f"{r['line_1000rpm']} {r['line_hz']:.0f} Hz ({r['mode_hz'] / r['line_hz']:.3f})"
        print(f"{r['J_load']:8.3g} {r['mode_hz']:8.1f}Hz {r['mode_zeta']:6.3f} {near:>25} {r['fit_rms_rel']:8.3f} "
              f"{100 * r['held_out_mean_abs_rel']:8.1f}%   {e1000} %")
    lines = mesh_lines()
    print(f"at 1000 rpm f_m1 = {1000 * lines['1 f_m1']:.1f} Hz, f_m2 = {1000 * lines['1 f_m2']:.1f} Hz; "
          "fit RMS: RMS relative residual at 500 and 1500 rpm; held-out: mean |error| at 1000 and 2000 rpm "
          "(30-100 N*m)")
    if png:
        print(f"wrote {png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
