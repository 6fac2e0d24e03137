"""`reducer-fmu` command line: build, info, modes, testbench, ddr-ratios, demo."""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
from importlib.metadata import entry_points
from pathlib import Path

import numpy as np

from . import reducers
from .params import parse_assignments
from .units import ARCMIN

DEFAULT_BUILD = Path("build")


def _fmu_path(name: str, build_dir: Path) -> Path:
    p = Path(name)
    if p.suffix == ".fmu":
        return p
    return build_dir / f"{reducers.get(name).fmu_name}.fmu"


def _build_specs(args) -> list:
    """The specs ``build`` builds: the named reducers (default all), or with
    --preset the compact reducer with a catalogue unit's values."""
    if not args.preset:
        return [reducers.get(n) for n in (args.models or [s.name for s in reducers.all_specs()])]
    from .reducers import catalogue
    if args.models not in ([], ["compact"]):
        raise SystemExit(f"error: --preset sets the compact reducer's values; got models {' '.join(args.models)}")
    try:
        return [catalogue.preset_spec(catalogue.lookup(args.preset))]
    except (KeyError, ValueError, FileNotFoundError) as e:
        raise SystemExit(f"error: --preset: {e.args[0] if e.args else e}")


def cmd_build(args) -> int:
    from .fmu.build import build_fmu, validate
    from .fmu.native import build_native
    bad = 0
    specs = _build_specs(args)
    values = parse_assignments(args.set)
    if args.native and args.plugin:
        raise SystemExit("error: --native and --plugin build different things; give one")
    if (values or args.name) and not (args.native or args.plugin):
        raise SystemExit("error: --set and --name bake a native FMU's or plugin model's parameters (add "
                         "--native or --plugin); the Python FMU takes every parameter at run time")
    if args.name and len(specs) != 1:
        raise SystemExit(f"error: --name {args.name} names one FMU, but {len(specs)} models are given")
    if args.plugin:
        return _build_plugin(specs, values, args)
    if args.fmi != 2 and not args.native:
        raise SystemExit(f"error: --fmi {args.fmi} builds native FMUs (add --native); the Python FMUs are FMI 2.0")
    for spec in specs:
        if args.native:
            dest = args.dest / ("native" if args.fmi == 2 else f"fmi{args.fmi}")
            path = build_native(spec, dest, values=values, name=args.name, fmi=args.fmi)
        else:
            path = build_fmu(spec, args.dest)
        problems = validate(path)
        status = "ok" if not problems else f"{len(problems)} problem(s)"
        print(f"built {path}  fmpy validate: {status}")
        for p in problems:
            print(f"  - {p}")
        bad += len(problems)
    return 1 if bad else 0


def _build_plugin(specs, values, args) -> int:
    """Model files for the MuJoCo plugin into DEST/plugin/<Name>.rcm."""
    from .fmu.native import plugin_model_bytes
    dest = args.dest / "plugin"
    dest.mkdir(parents=True, exist_ok=True)
    for spec in specs:
        stem = args.name or spec.fmu_name
        if not stem.isidentifier():
            raise SystemExit(f"error: --name {stem!r} must be an identifier (letters, digits, _)")
        path = dest / f"{stem}.rcm"
        path.write_bytes(plugin_model_bytes(spec, values))
        print(f"built {path}  (MuJoCo plugin model: <config key=\"model\" value=\"{path.resolve()}\"/>)")
    return 0


def cmd_catalogue(args) -> int:
    from .reducers import catalogue
    rows = [catalogue.summary(u) for u in catalogue.units()]
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    print(f"{'name':<13} {'kind':<12} {'ratio':>5} {'rated':>6} {'peak':>6} {'K1':>7} {'K2':>7} {'K3':>7} "
          f"{'T1':>5} {'T2':>5} {'hyst':>5} {'lost':>5} {'acc':>5} {'J_out':>6} {'T_nl0':>6}")
    print(f"{'':<13} {'':<12} {'':>5} {'N.m':>6} {'N.m':>6} {'kN.m/r':>7} {'kN.m/r':>7} {'kN.m/r':>7} "
          f"{'N.m':>5} {'N.m':>5} {'amin':>5} {'amin':>5} {'amin':>5} {'kg.m2':>6} {'N.m':>6}")
    for r in rows:
        nl = f"{r['no_load_torque']:6.2f}" if r["no_load_torque"] is not None else f"{'-':>6}"
        hy = f"{r['hysteresis_loss_rad'] / ARCMIN:5.2f}" if r["hysteresis_loss_rad"] is not None else f"{'-':>5}"
        print(f"{r['name']:<13} {r['kind']:<12} {r['ratio']:5g} {r['rated_torque']:6g} {r['peak_torque']:6g} "
              f"{r['K1'] / 1e3:7.1f} {r['K2'] / 1e3:7.1f} {r['K3'] / 1e3:7.1f} {r['T1']:5g} {r['T2']:5g} {hy} "
              f"{r['lost_motion_rad'] / ARCMIN:5.2f} {r['transmission_accuracy_rad'] / ARCMIN:5.2f} "
              f"{r['output_inertia']:6.3g} {nl}")
    for doc in sorted({r["source"] for r in rows}):
        print(f"source: {doc}")
    print("T_nl0: no-load torque at the output at standstill (torque constant x no-load current).\n"
          "Build one: reducer-fmu build compact --preset NAME [--native|--plugin] [--set NAME=VALUE]; "
          "the sources of every value: docs/catalogue.md")
    return 0


def cmd_mujoco(args) -> int:
    from .mujoco.robot import print_summary, robot_plots, run_robot
    joints = {}
    for item in args.joint or []:
        if "=" not in item and not args.compare:
            raise SystemExit(f"error: --joint {item!r}: expected JOINT=MODEL_OR_FMU")
        j, _, v = item.partition("=")
        joints[j.strip()] = v.strip()
    mode = "fmu" if args.fmu else "plugin"
    kw = dict(mode=mode, fix_base=args.fix_base, scenario=args.scenario, amplitude=args.amplitude,
              frequency=args.frequency, duration=args.duration, timestep=args.timestep, bandwidth=args.bandwidth,
              values=parse_assignments(args.set), build_dir=args.build_dir, servo=args.servo,
              servo_rate=args.servo_rate)
    if args.sweep and args.compare:
        raise SystemExit("error: --sweep and --compare are different studies; give one")
    if args.sweep:
        return _mujoco_sweep(args, joints, kw)
    if args.compare:
        return _mujoco_compare(args, joints, kw)
    res = _robot_report(args, lambda: run_robot(args.robot, joints, progress=not args.json, **kw), robot_plots,
                        lambda r: r.summary(), print_summary)
    return 0 if res.stable else 1


def _robot_report(args, call, plots, as_json, show):
    """Run ``call`` (a bad argument's error as the exit message), write its
    plots with --plot, print it as JSON with --json or else with ``show``."""
    try:
        res = call()
    except (KeyError, ValueError, FileNotFoundError) as e:
        raise SystemExit(f"error: {e.args[0] if e.args else e}")
    if args.plot:
        for p in plots(res, args.plot, title=Path(args.robot).stem):
            print(f"wrote {p}", file=sys.stderr if args.json else sys.stdout)
    if args.json:
        print(json.dumps(as_json(res), indent=2))
    else:
        show(res)
    return res


def _mujoco_sweep(args, joints, kw) -> int:
    from .mujoco.robot import sweep_plots, sweep_robot
    name, sep, vals = args.sweep.partition("=")
    try:
        values = [float(v) for v in vals.split(",") if v.strip()]
    except ValueError:
        raise SystemExit(f"error: --sweep {args.sweep!r}: expected NAME=V1,V2,... with numbers")
    if not sep or not name or not values:
        raise SystemExit(f"error: --sweep {args.sweep!r}: expected NAME=V1,V2,...")
    def show(sw):
        print(f"{kw['scenario']} over {sw['name']}:")
        print(f"  {sw['name']:>16}  {'joint':<16}{'TE p-p':>9}{'|tau| max':>11}{'tracking':>10}  stable")
        for v, r in zip(sw["values"], sw["runs"]):
            for j, m in r["joints"].items():
                print(f"  {v:>16.6g}  {j:<16}{m['te_pp_arcmin']:>9.3f}{m['tau_out_max_Nm']:>11.3f}"
                      f"{m['tracking_rms_rad']:>10.2e}  {r['stable']}")

    sw = _robot_report(args, lambda: sweep_robot(args.robot, joints, name.strip(), values, scheduler=args.scheduler,
                                                 progress=not args.json, **kw), sweep_plots, lambda x: x, show)
    return 0 if all(r["stable"] for r in sw["runs"]) else 1


def _mujoco_compare(args, joints, kw) -> int:
    from .mujoco.robot import compare_plots, compare_robot, compare_summary
    models = [v.strip() for v in args.compare.split(",") if v.strip()]
    if any(joints.values()):
        raise SystemExit("error: --compare sets the reducer of every --joint; give the joints without =MODEL")

    def show(s):
        print(f"{kw['scenario']} through the {kw['mode']}, {len(s)} reducers:")
        print(f"  {'reducer':<16}{'joint':<16}{'TE p-p':>9}{'windup':>9}{'|tau| max':>11}{'tracking':>10}"
              f"{'P max':>9}{'E out':>8}  x RT   stable")
        print(f"  {'':<16}{'':<16}{'[arcmin]':>9}{'[arcmin]':>9}{'[N m]':>11}{'rms [rad]':>10}{'[W]':>9}{'[J]':>8}")
        for model, r in s.items():
            for j, m in r["joints"].items():
                print(f"  {model:<16}{j:<16}{m['te_pp_arcmin']:>9.3f}{m['windup_arcmin']:>9.3f}"
                      f"{m['tau_out_max_Nm']:>11.3f}{m['tracking_rms_rad']:>10.2e}{m['motor_power_max_W']:>9.1f}"
                      f"{m['motor_energy_out_J']:>8.2f}  {r['real_time_factor']:5.1f}  {r['stable']}")

    res = _robot_report(args, lambda: compare_robot(args.robot, list(joints), models, progress=False, **kw),
                        compare_plots, compare_summary, lambda r: show(compare_summary(r)))
    return 0 if all(r.stable for r in res.values()) else 1


def cmd_ssp(args) -> int:
    from .fmu.ssp import parse_variant, write_ssp
    try:
        variants = dict(parse_variant(v) for v in (args.variant or ["nominal"]))
        if len(variants) != len(args.variant or ["nominal"]):
            raise ValueError("two --variant options have the same name")
        path = write_ssp(reducers.get(args.model), args.output, values=parse_assignments(args.set),
                         variants=variants, fmi=args.fmi, name=args.name)
    except (KeyError, ValueError) as e:
        raise SystemExit(f"error: {e.args[0] if e.args else e}")
    print(f"wrote {path}: {', '.join(variants)} (default {next(iter(variants))}), FMI {args.fmi}.0 native FMU")
    return 0


def parameter_table(spec, values: dict) -> dict:
    """{name: {value (SI), unit, description, source}} of every parameter."""
    return {p.name: {"value": values[p.name], "unit": p.unit, "description": p.description,
                     "source": p.source} for p in spec.all_params}


def info(name: str, params: bool = False) -> dict:
    from .engine.modes import damping_ratios, modes
    from .reducers.contract import coupling, lost_motion
    spec = reducers.get(name)
    cosim = spec.build({})
    md = modes(cosim)
    c = coupling(cosim)
    orders = cosim.excitation_orders
    extra = {"parameters": parameter_table(spec, cosim.params)} if params else {}
    return {
        "model": spec.fmu_name, "ratio": cosim.ratio, "n_dof": cosim.n_dof,
        "dofs": list(cosim.dof_names),
        "effective_output_stiffness_Nm_per_rad": c.stiffness,
        "effective_output_stiffness_Nm_per_arcmin": c.stiffness * ARCMIN,
        "lost_motion_arcmin": lost_motion(spec) / ARCMIN,
        "input_inertia_at_output_kg_m2": c.input_inertia,
        "flange_inertia_kg_m2": c.flange_inertia,
        "natural_frequencies_Hz (flange held, input free)": [float(f) for f in md.frequencies_hz[:6]],
        "damping_ratios (flange held, input free)": damping_ratios(cosim, md)[:6],
        "windup_damper_Nms_per_rad": (float(cosim.arrays.fr_cv[cosim.friction_names.index("windup")])
                                      if "windup" in cosim.friction_names else None),
        "zeta_windup": cosim.params.get("zeta_windup"),
        "highest_frequency_Hz": cosim.omega_max / (2 * math.pi),
        "excitation_Hz_per_1000rpm_input": {k: v * 1000.0 / 60.0 for k, v in orders.items()},
        **extra,
    }


def cmd_info(args) -> int:
    d = info(args.model, params=args.params)
    if args.json:
        print(json.dumps(d, indent=2))
        return 0
    dofs = ", ".join(d["dofs"]) if len(d["dofs"]) <= 6 else ", ".join(d["dofs"][:4]) + ", ..."
    print(f"{d['model']}: signed ratio {d['ratio']:g}, {d['n_dof']} DOF ({dofs})")
    print(f"  effective torsional stiffness at the output (input held): "
          f"{d['effective_output_stiffness_Nm_per_rad']:.4g} N·m/rad "
          f"= {d['effective_output_stiffness_Nm_per_arcmin']:.4g} N·m/arcmin; lost motion "
          f"{d['lost_motion_arcmin']:.3g} arcmin")
    print(f"  inertia at the output: input side {d['input_inertia_at_output_kg_m2']:.4g} kg·m², "
          f"output member {d['flange_inertia_kg_m2']:.4g} kg·m²")
    fr = d["natural_frequencies_Hz (flange held, input free)"]
    print("  natural frequencies, flange held, input free [Hz]: " + ", ".join(f"{f:.1f}" for f in fr))
    zs = d["damping_ratios (flange held, input free)"]
    print("  their damping ratios [%]: " + ", ".join("-" if z is None else f"{100 * z:.2f}" for z in zs)
          + " (reducer-fmu modes: the dampers that give them; docs/damping.md)")
    if d["windup_damper_Nms_per_rad"] is not None:
        print(f"  windup damper across the reducer: {d['windup_damper_Nms_per_rad']:.4g} N·m·s/rad at the output "
              f"(zeta_windup = {d['zeta_windup']:g})")
    print("  excitation frequencies per 1000 rpm input [Hz]:")
    for k, v in d["excitation_Hz_per_1000rpm_input"].items():
        print(f"    {k:<26} {v:10.3f}")
    if args.params:
        print("  parameters (SI) and their sources:")
        for k, p in d["parameters"].items():
            print(f"    {k:<18} {p['value']:<12.6g} {p['unit']:<10} {p['source']}")
    return 0


def modes_table(name: str, values=None) -> dict:
    """Natural frequencies of reducer ``name`` built with parameters
    ``values`` (SI; default the presets), the prescribed DOFs held: each
    mode's family, its three DOFs of largest kinetic-energy share, its three
    elements of largest strain-energy share (engine.modes.strain_energy_shares),
    its damping ratio while running (engine.modes.damping_ratios) and the
    three dampers of largest share in it (engine.modes.damping_shares)."""
    from .engine.modes import damping_ratios, damping_shares, modes, strain_energy_shares
    spec = reducers.get(name)
    m = spec.build(dict(values or {}))
    md = modes(m)
    kinds = spec.mode_families(m, md) if spec.mode_families else ["-"] * len(md.frequencies_hz)
    rows = []
    M = m.arrays.mfull if m.arrays.mfull.shape[0] else np.diag(m.arrays.mass)
    U = strain_energy_shares(m, md)
    dampers, D = damping_shares(m, md)
    for k, (f, kind, zeta) in enumerate(zip(md.frequencies_hz, kinds, damping_ratios(m, md))):
        shape = md.shapes[:, k]
        top = np.argsort(-np.abs(shape * (M @ shape)))[:3]     # largest kinetic-energy shares
        strain = ([{"element": m.element_names[e], "share": float(U[e, k])} for e in np.argsort(-U[:, k])[:3]]
                  if f > 0 else [])
        damped = ([{"damper": dampers[j], "share": float(D[j, k])} for j in np.argsort(-D[:, k])[:3]]
                  if np.isfinite(D[:, k]).all() else [])
        rows.append({"mode": k + 1, "f_Hz": float(f), "zeta": zeta, "family": kind,
                     "largest": [m.dof_names[i] for i in top], "strain_energy": strain, "damping": damped})
    held = [m.dof_names[i] for i in np.flatnonzero(m.arrays.prescribed)]
    return {"model": spec.fmu_name, "layout": (f"{', '.join(held)} held" if held else "no DOF held"),
            "values": dict(values or {}), "modes": rows}


def cmd_modes(args) -> int:
    t = modes_table(args.model, parse_assignments(args.set))
    if args.json:
        print(json.dumps(t, indent=2))
        return 0
    print(f"{t['model']} natural frequencies ({t['layout']}"
          + "".join(f"; {k} = {v:g}" for k, v in t["values"].items()) + "):")
    print(f"  {'mode':>4} {'f [Hz]':>12} {'zeta':>7}  {'family':<13}  {'largest kinetic-energy shares':<44}"
          f"  {'largest strain-energy shares':<52}  largest shares of zeta (the dampers that give it)")
    for r in t["modes"]:
        z = f"{r['zeta']:7.4f}" if r["zeta"] is not None else f"{'-':>7}"
        strain = ", ".join(f"{s['element']} {100 * s['share']:.0f} %" for s in r["strain_energy"]) or "-"
        damped = ", ".join(f"{d['damper']} {100 * d['share']:.0f} %" for d in r["damping"]) or "-"
        print(f"  {r['mode']:4d} {r['f_Hz']:12.1f} {z}  {r['family']:<13}  {', '.join(r['largest']):<44}  "
              f"{strain:<52}  {damped}")
    return 0


def _print_matrix(rows) -> None:
    extra = list(rows[0].get("extra", {})) if rows else []
    head = (f"{'input rpm':>9} {'load N·m':>8} {'out rpm':>9} {'kin rpm':>9} {'TE p-p′':>8} "
            f"{'TE RMS′':>8}" + "".join(f" {n + ' p-p':>15} {n + ' RMS':>15}" for n in extra))
    print(head)
    for r in rows:
        line = (f"{r['speed_rpm']:9.0f} {r['load_Nm']:8.0f} {r['mean_output_speed_rpm']:9.4f} "
                f"{r['kinematic_output_speed_rpm']:9.4f} {r['te_pp_arcmin']:8.4f} {r['te_rms_arcmin']:8.4f}")
        line += "".join(f" {r['extra'][n]['pp']:15.4g} {r['extra'][n]['rms']:15.4g}" for n in extra)
        print(line)
    if extra:
        print("(TE in arcmin; accelerations in m/s²)")


def cmd_testbench(args) -> int:
    from .bench import matrix, testbench
    path = _fmu_path(args.model, args.build_dir / "native" if args.native else args.build_dir)
    if not path.exists():
        print(f"error: {path} does not exist; run `reducer-fmu build{' --native' if args.native else ''}` "
              "first", file=sys.stderr)
        return 2
    values = parse_assignments(args.set)      # bench.testbench refuses what the FMU cannot take
    if args.matrix:
        kw = {"start_values": values}
        if args.speeds:
            kw["speeds_rpm"] = args.speeds
        if args.loads:
            kw["loads_nm"] = args.loads
        rows = matrix(path, duration=args.duration, dt=args.dt, transient=args.transient, **kw)
        if args.json:
            print(json.dumps(rows, indent=2))
        else:
            print(f"{path.stem} test matrix ({args.duration:g} s per run)")
            _print_matrix(rows)
        return 0
    sv = {} if args.start_loaded is None else {"start_loaded": args.start_loaded}
    sv.update(values)
    res = testbench(path, speed_rpm=args.speed_rpm, load_nm=args.load_nm, duration=args.duration,
                    dt=args.dt, transient=args.transient, start_values=sv)
    s = res.summary()
    if args.plot:
        from .analysis.plots import bench_plots
        from .bench import spec_of
        title = f"{path.stem} {res.speed_rpm:g} rpm, {res.load_nm:g} N·m"
        s["plots"] = bench_plots(res, args.plot, title=title, excitations=res.excitations)
        from .bench_reports import BENCH_REPORTS
        spec = spec_of(path)
        if spec is not None and spec.name in BENCH_REPORTS:
            s["plots"] += BENCH_REPORTS[spec.name](path, res, args.plot, title)
    if args.json:
        print(json.dumps(s, indent=2))
        return 0
    print(f"{path.stem} on the bench: {s['speed_rpm']:g} rpm input, {s['load_Nm']:g} N·m brake, "
          f"{s['analysed_s']:.3f} s analysed")
    print(f"  mean output speed   {s['mean_output_speed_rpm']:.6f} rpm "
          f"(kinematic {s['kinematic_output_speed_rpm']:.6f})")
    print(f"  mean tau_out        {s['mean_tau_out_Nm']:.4f} N·m, mean motor torque "
          f"{s['mean_tau_motor_Nm']:.5f} N·m")
    print(f"  TE                  mean {s['te_mean_arcmin']:.4f}, p-p {s['te_pp_arcmin']:.4f}, "
          f"RMS {s['te_rms_arcmin']:.4f} arcmin")
    print(f"  tau_out ripple      p-p {s['tau_out_ripple_pp_Nm']:.4f}, RMS "
          f"{s['tau_out_ripple_rms_Nm']:.4f} N·m")
    d = s["dominant_output_velocity"]
    print(f"  output velocity     dominant component {d['f_Hz']:.2f} Hz, {d['amp_rad_s']:.4g} rad/s "
          f"({d['amp_rpm']:.4g} rpm) {d['source']} (d(phi_load)/dt de-meaned, FFT; "
          f"resolution {d['resolution_Hz']:.2f} Hz)")
    for key, unit, lab in (("output_speed_peaks", "amp_rpm", "rpm"), ("tau_out_peaks", "amp_Nm", "N·m")):
        print(f"  largest peaks of {key.replace('_peaks', '').replace('_', ' ')}:")
        for p in s[key]:
            print(f"    {p['f_Hz']:10.2f} Hz  {p[unit]:.4g} {lab}  {p['source']}")
    for name, e in s.get("extra", {}).items():
        print(f"  {name:<18}  p-p {e['pp']:.4g}, RMS {e['rms']:.4g}; peaks: "
              + ", ".join(f"{p['f_Hz']:.1f} Hz {p['amp']:.3g}" + (f" ({p['source']})" if p['source'] else "")
                          for p in e["peaks"][:4]))
    for f in s.get("plots", []):
        print(f"  wrote {f}")
    return 0


def cmd_calibrate(args) -> int:
    import dataclasses

    from .analysis.calibrate import (ROUGH_STEP, ROUGH_TOL, Bench, calibrate, is_rough, predict, read_conditions,
                                     split)
    spec = reducers.get(args.model)
    bench = Bench(spec.name, args.quantity, stat=args.stat, duration=args.duration, transient=args.transient,
                  tol=args.tol, values=tuple(sorted(parse_assignments(args.set).items())),
                  bandwidth=args.bandwidth, sample_rate=args.sample_rate, at_load=tuple(args.at_load or ()))
    conds = every = read_conditions(args.data, args.column)
    for drop in args.drop or ():
        conds, gone = split(conds, drop)
        print(f"dropped {len(gone)} condition(s) with {drop}", file=sys.stderr)
    fit_set, held = split(conds, args.holdout) if args.holdout else (conds, [])
    bounds = {}
    for item in args.bounds or ():
        name, sep, rng = item.partition("=")
        a, comma, b = rng.partition(",")
        try:
            bounds[name] = (float(a), float(b))
        except ValueError:
            raise ValueError(f"--bounds {item!r}: expected NAME=LO,HI") from None
        if not (sep and comma):
            raise ValueError(f"--bounds {item!r}: expected NAME=LO,HI")
    r = calibrate(bench, args.fit, fit_set, held_out=held, start=parse_assignments(args.start, "--start"),
                  bounds=bounds, scheduler=args.scheduler, workers=args.workers)
    predicted = []
    if args.predict_stat:      # every condition of the file, dropped ones too, with the fitted values
        other = dataclasses.replace(bench, stat=args.predict_stat)
        fitted = dict(zip(r.names, r.values))
        predicted = [dict(speed_rpm=c.speed_rpm, load_Nm=c.load_nm, predicted=predict(other, fitted, c))
                     for c in every]
    files = []
    if args.plot:
        from .analysis.plots import calibration_plot
        files = calibration_plot(r, args.plot, title=f"{spec.fmu_name}: {args.stat} of {args.quantity}")
    if args.json:
        d = r.to_dict()
        d["plots"] = [str(f) for f in files]
        if predicted:
            d[f"predicted_{args.predict_stat}"] = predicted
        print(json.dumps(d, indent=2))
        return 0
    print(f"{spec.fmu_name}: {args.stat} of {args.quantity} against {args.column} of {args.data} "
          f"({len(fit_set)} conditions fitted, {len(held)} held out; {r.nfev} evaluations; {r.status})")
    for n, v, se, (lo, hi), x0 in zip(r.names, r.values, r.stderr, r.ci95, r.start):
        print(f"  {n:<16} {v:.5g}  (std. error {se:.2g}, 95 % interval {lo:.5g} .. {hi:.5g}; start {x0:.5g})"
              + ("  AT ITS BOUND: the data push it out of range, the interval means nothing" if n in r.at_bound
                 else ""))
    for title, rows in (("fitted on", r.fitted_on), ("held out", r.held_out)):
        if rows:
            print(f"  {title}:  {'rpm':>6} {'N·m':>6} {'measured':>10} {'predicted':>10} {'error':>8}")
            for q in rows:
                print(f"  {'':10} {q['speed_rpm']:6.0f} {q['load_Nm']:6.0f} {q['measured']:10.4g} "
                      f"{q['predicted']:10.4g} {100 * q['rel_error']:7.1f} %"
                      + (f"  ROUGH ({100 * q['roughness']:.3g} %)" if is_rough(q) else ""))
    if r.held_out:
        print(f"  held-out mean |error| {100 * r.held_out_mean_abs_rel_error:.1f} %")
    if r.speed_exponents:
        print("  growth with speed, value ~ speed^n (ln-ln least squares over each load's speeds):")
        for q in r.speed_exponents:
            print(f"  {'':10} {q['load_Nm']:6.0f} N·m ({q['speeds']} speeds): measured n = {q['measured']:.2f} "
                  f"(between speeds {', '.join(f'{x:.2f}' for x in q['local_measured'])}), predicted n = "
                  f"{q['predicted']:.2f} ({', '.join(f'{x:.2f}' for x in q['local_predicted'])})")
    if r.rough:
        worst = max(q["roughness"] for q in r.rough)
        print(f"  ROUGH: {len(r.rough)} condition(s) whose prediction jumps by up to {100 * worst:.3g} % of "
              f"the measured value under a {100 * ROUGH_STEP:g} % change of the parameters (more than "
              f"{100 * ROUGH_TOL:g} %: e.g. a mesh rattling in its backlash). Their Jacobian rows are noise: "
              "the intervals mean nothing while they are fitted, and their errors would change with any "
              "small change of the model; --drop them or choose a condition that holds the flanks in "
              "contact.")
    if predicted:
        print(f"  predicted {args.predict_stat} of {args.quantity} with the fitted values, every condition:")
        print(f"  {'':10} {'rpm':>6} {'N·m':>6} {args.predict_stat:>10}")
        for q in predicted:
            print(f"  {'':10} {q['speed_rpm']:6.0f} {q['load_Nm']:6.0f} {q['predicted']:10.4g}")
    for f in files:
        print(f"wrote {f}")
    return 0


def cmd_counterweights(args) -> int:
    spec = reducers.get(args.model)
    if spec.balance is None:
        have = [s.name for s in reducers.all_specs() if s.balance is not None]
        print(f"error: {spec.name} has no counterweights (reducers with a balance: {', '.join(have)})",
              file=sys.stderr)
        return 2
    r = spec.balance(parse_assignments(args.set), args.speed_rpm)
    if args.json:
        print(json.dumps(r, indent=2))
        return 0
    print(f"{spec.fmu_name}: two-plane balance of each crankshaft at {r['speed_rpm']:g} rpm "
          f"(phase difference {r['phase_difference_deg']:.4f} deg)")
    for f in r["inertia_forces_per_crank"]:
        print(f"  plate {f['plate']} on each crank: (m_plate/2 + m_bearing) = {f['mass_kg']:.2f} kg at e, "
              f"phase {f['phase_deg']:9.4f} deg, plane z = {f['z_mm']:+.0f} mm: {f['force_N']:.1f} N")
    print(f"  {'crank':<8} {'plane':<5} {'z [mm]':>7} {'mass [kg]':>9} {'radius [mm]':>11} "
          f"{'phase [deg]':>11} {'m r [kg mm]':>11} {'force [N]':>9}")
    for c in r["counterweights"]:
        print(f"  {c['crank']:<8} {c['plane']:<5} {c['z_mm']:7.0f} {c['mass_kg']:9.3f} {c['radius_mm']:11.3f} "
              f"{c['phase_deg']:11.4f} {c['m_r_kg_mm']:11.3f} {c['force_N']:9.1f}")
    for q in r["residual"]:
        print(f"  left on the {q['crank']} crank: force {q['force_N']:.2e} N, moment {q['moment_Nm']:.2e} N·m")
    return 0


def cmd_ddr_ratios(args) -> int:
    from .reducers.ddr_kinematics import ETA_MESH, search
    preset = {p.name: p.default for p in reducers.get("ddr").params}
    m_n, beta = preset["m_n"], preset["beta"]
    found = search(args.target, min_teeth=args.min_teeth, max_teeth=args.max_teeth,
                   tolerance=args.tolerance, limit=args.limit)
    rows = [dict(ratio_error=e, **ts.describe(m_n, beta)) for e, ts in found]
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    if not rows:
        print(f"no compatible tooth set within {args.tolerance:g} of {args.target:g} "
              f"({args.min_teeth}..{args.max_teeth} teeth)")
        return 1
    print(f"compatible tooth sets for i = {args.target:g} ({args.min_teeth}..{args.max_teeth} teeth; "
          "z3 = z2, z7 = z6; z5 z2 = z6 z1)")
    print(f"{'z1':>3} {'z2':>3} {'z4':>3} {'z5':>3} {'z6':>3} {'z8':>3}  {'ratio':>10} {'error':>9}  "
          f"{'mesh power':>10} {'eta est.':>8} {'v_pitch':>9} hunting")
    for r in rows:
        z = r["teeth"]
        print(f"{z['z1']:3d} {z['z2']:3d} {z['z4']:3d} {z['z5']:3d} {z['z6']:3d} {z['z8']:3d}  "
              f"{r['ratio']:10.5f} {r['ratio_error']:9.2e}  {sum(r['mesh_power'].values()):10.2f} "
              f"{r['efficiency_estimate']:8.4f} {r['pitch_speed_per_1000rpm']:7.3f} m/s "
              f"{'yes' if r['hunting'] else 'no'}")
    print(f"mesh power: power the meshes carry in the carrier frame per input power; eta est.: "
          f"1 - {1 - ETA_MESH:g} x mesh power ({100 * (1 - ETA_MESH):g} % loss per mesh); v_pitch: "
          f"fastest pitch-line speed in the carrier frame at 1000 rpm input (the DDR preset's "
          f"m_n {m_n * 1e3:g} mm, {math.degrees(beta):g} deg spiral)")
    return 0


def cmd_demo(args) -> int:
    """Build and validate every FMU, run the bench study and the installed
    demo studies (the MuJoCo leg co-simulation); write build/report/."""
    from .fmu.build import build_fmu, validate
    report_dir = args.build_dir / "report"
    report_dir.mkdir(parents=True, exist_ok=True)
    summary = {"fmus": {}, "testbench": {}}
    bad = 0
    for spec in reducers.all_specs():
        path = args.build_dir / f"{spec.fmu_name}.fmu"
        if args.rebuild or not path.exists():
            path = build_fmu(spec, args.build_dir)
        problems = validate(path)
        bad += len(problems)
        summary["fmus"][spec.fmu_name] = {"path": str(path), "fmpy_validate_problems": problems}
        print(f"{path}: fmpy validate {'ok' if not problems else problems}")
    if bad:
        print("error: FMU validation failed", file=sys.stderr)
        return 1
    from .analysis.plots import bench_plots
    from .bench import testbench
    for spec in reducers.all_specs():
        path = args.build_dir / f"{spec.fmu_name}.fmu"
        res = testbench(path, duration=1.0)          # at the reducer's own bench
        s = res.summary()
        s["plots"] = bench_plots(res, report_dir / f"testbench_{spec.name}",
                                 title=f"{spec.fmu_name} {res.speed_rpm:g} rpm, "
                                 f"{res.load_nm:g} N·m", excitations=res.excitations)
        summary["testbench"][spec.fmu_name] = s
        print(f"{spec.fmu_name} bench: TE p-p {s['te_pp_arcmin']:.4f} arcmin, tau_out ripple p-p "
              f"{s['tau_out_ripple_pp_Nm']:.3f} N·m, plots in {report_dir / f'testbench_{spec.name}'}")
    # applications on top of the package register their demo studies (joint_demo: the
    # MuJoCo leg) as entry points, so the command line does not import them
    studies = entry_points(group="reducer_fmu.demo")
    for ep in studies:
        summary[ep.name] = ep.load()(args.build_dir, report_dir, full=args.full)
    if not studies:
        summary["leg"] = "no demo study is installed (joint_demo registers the MuJoCo leg)"
    out = report_dir / "summary.json"
    out.write_text(json.dumps(summary, indent=2, default=float))
    print(f"wrote {out}")
    # The demo has run Python FMUs in this process; pythonfmu's export library
    # can abort while the interpreter finalises after them (PythonFMU issue
    # #228: "corrupted double-linked list", exit 134, with every result
    # written). Everything is flushed and closed here, so end without the
    # finalisation that crashes.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


def _study(args, **kw):
    from .analysis.sweep import Study
    if args.model != "ks":
        reducers.get(args.model)
    return Study(args.model, mesh=args.mesh, speed=args.speed, load=args.load,
                 values=tuple(sorted(parse_assignments(args.set).items())), x0=args.x0, **kw)


def cmd_response(args) -> int:
    from .analysis.signals import Spectrum
    from .analysis.sweep import response
    study = _study(args, lyapunov=True)
    p, r, sc = response(study, args.speed)
    files = []
    if args.plot:
        from .analysis.plots import response_plots
        args.plot.mkdir(parents=True, exist_ok=True)
        spec = r.spectrum()
        spec = Spectrum(spec.f * r.mesh_period, sc.displacement(spec.amp))
        sec = np.column_stack([sc.displacement(r.section[:, 0]), sc.velocity(r.section[:, 1])])
        files.append(response_plots(sc.time(r.t), sc.displacement(r.x), sc.velocity(r.v), sec, spec,
                                    args.plot / "response.png",
                                    title=f"{args.model} mesh {args.mesh}, Ω = {p.omega:.4g}: {p.motion}"))
    if args.json:
        print(json.dumps(p.row() | {"files": files}, indent=1))
        return 0
    rpm = "" if p.speed_rpm is None else f" ({p.speed_rpm:.0f} r/min input)"
    print(f"{args.model} mesh {sc.mesh}, Omega = {p.omega:.5g}{rpm}: {p.motion}, {p.distinct} distinct "
          f"section points, impacts: {p.impacts}")
    if p.lyapunov is not None:
        print(f"largest Lyapunov exponent {p.lyapunov:+.4f} ± {p.lyapunov_stderr:.4f} per mesh period")
    print(f"x/b from {p.x_min:.4f} to {p.x_max:.4f} (p-p {p.x_pp:.4f} = {p.x_pp_si:.4g} model units); "
          f"main line {p.main_frequency_hz:.6g} Hz, amplitude {p.main_amplitude:.4f} b; transient "
          f"{p.transient_periods} mesh periods{'' if p.settled else ' (not settled)'}")
    print(f"omega_n = {sc.omega_n:.6g} rad/s, b = {sc.length:.4g}, m_e = {sc.mass:.4g}, k = {sc.stiffness:.4g}")
    for f in files:
        print(f"wrote {f}")
    return 0


def cmd_bifurcation(args) -> int:
    from .analysis.sweep import sweep, write_outputs
    if args.points < 1:
        raise ValueError(f"--points = {args.points} must be >= 1")
    study = _study(args, param=args.param, lyapunov=not args.no_lyapunov,
                   continuation=args.continuation)
    values = np.linspace(args.from_, args.to, args.points)
    points = sweep(study, values, scheduler=args.scheduler, workers=args.workers, progress=True)
    files = write_outputs(points, study, args.plot) if args.plot else []
    if args.json:
        print(json.dumps({"points": [p.row() for p in points], "files": files}, indent=1))
        return 0
    print(f"{args.model}, mesh {args.mesh}: {args.param} from {args.from_:g} to {args.to:g}, "
          f"{args.points} points")
    print(f"{args.param:>12} {'Omega':>7} {'rpm':>8}  {'motion':<10} {'distinct':>8} "
          f"{'lambda/T':>9} {'x_pp/b':>7}  settled")
    for p in points:
        rpm = "" if p.speed_rpm is None else f"{p.speed_rpm:.0f}"
        lam = "" if p.lyapunov is None else f"{p.lyapunov:+.4f}"
        print(f"{p.value:12.5g} {p.omega:7.4f} {rpm:>8}  {p.motion:<10} {p.distinct:8d} {lam:>9} "
              f"{p.x_pp:7.3f}  {'yes' if p.settled else 'no'}")
    if points and points[0].excitation_periods != 1:
        n = points[0].excitation_periods
        print(f"periods count periods of the combined mesh excitation: {n} mesh periods each"
              if n else "the meshes' frequencies are incommensurate: periods count mesh periods")
    for f in files:
        print(f"wrote {f}")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="reducer-fmu", description=__doc__)
    sub = ap.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("build", help="build every FMU into build/ and validate each with fmpy")
    b.add_argument("models", nargs="*", help="reducer names (default: all)")
    b.add_argument("--dest", type=Path, default=DEFAULT_BUILD)
    b.add_argument("--native", action="store_true", help="native FMUs (C core, no Python in the "
                   "importer) into DEST/native/, compiled with gcc")
    b.add_argument("--set", action="append", metavar="NAME=VALUE", help="--native: bake a physical "
                   "parameter (SI); they are fixed in a native FMU")
    b.add_argument("--name", default=None, help="--native: FMU name of the baked variant "
                   "(default: the reducer's)")
    b.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="--native: the FMI version (3: into "
                   "DEST/fmi3/)")
    b.add_argument("--plugin", action="store_true", help="model files for the MuJoCo actuator plugin "
                   "into DEST/plugin/ (reducer_fmu.mujoco)")
    b.add_argument("--preset", default=None, metavar="UNIT_OR_FILE", help="the compact reducer with a "
                   "catalogue unit's values (reducer-fmu catalogue) or a unit's .toml/.json file; the FMU is "
                   "named after the unit")
    b.set_defaults(func=cmd_build)
    cat = sub.add_parser("catalogue", help="the catalogue units (strain-wave actuators) the compact reducer "
                         "takes as --preset, with their sources")
    cat.add_argument("--json", action="store_true", help="one JSON object per unit (SI values)")
    cat.set_defaults(func=cmd_catalogue)
    sp = sub.add_parser("ssp", help="an SSP 1.0 package: the reducer's native FMU and a parameter set per variant")
    sp.add_argument("model", help="reducer name")
    sp.add_argument("--set", action="append", metavar="NAME=VALUE", help="a physical parameter built into the FMU (SI)")
    sp.add_argument("--variant", action="append", metavar="NAME:K=V,K=V",
                    help="a parameter set of tunables (e.g. stiff:stiffness_scale=2); the first is the default; "
                    "none: one set 'nominal' with the FMU's start values")
    sp.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version of the FMU (2: what libcosim imports)")
    sp.add_argument("--name", default=None, help="FMU name (default: the reducer's)")
    sp.add_argument("-o", "--output", type=Path, required=True, help="the package, FILE.ssp")
    sp.set_defaults(func=cmd_ssp)
    mj = sub.add_parser("mujoco", help="reducers on named joints of any MuJoCo model: hold or sine, through "
                        "the actuator plugin or native FMUs")
    mj.add_argument("robot", help="MJCF file")
    mj.add_argument("--joint", action="append", metavar="JOINT=MODEL_OR_FMU",
                    help="a joint and its reducer: a reducer name, a plugin model file (.rcm) or, with --fmu, "
                    "an .fmu (a name means build-dir/native/<Name>.fmu); none: the model's own "
                    "reducer_fmu.reducer actuators")
    mj.add_argument("--set", action="append", metavar="NAME=VALUE", help="a parameter of every reducer (SI)")
    mj.add_argument("--fix-base", action="store_true", help="weld a floating base to the world")
    mj.add_argument("--scenario", choices=("hold", "sine"), default="hold")
    mj.add_argument("--amplitude", type=float, default=0.1, help="sine amplitude [rad]")
    mj.add_argument("--frequency", type=float, default=1.0, help="sine frequency [Hz]")
    mj.add_argument("--duration", type=float, required=True, help="simulated time [s]")
    mj.add_argument("--timestep", type=float, default=None, help="MuJoCo timestep [s] (default: the model's)")
    mj.add_argument("--bandwidth", type=float, default=30.0, help="joint control bandwidth [rad/s]")
    mj.add_argument("--servo", action="store_true", help="the reducer joints' PD inside the drive (its "
                    "position loop at --servo-rate within each step) instead of at the timestep")
    from .fmu.ports import SERVO_RATE
    mj.add_argument("--servo-rate", type=float, default=SERVO_RATE, metavar="HZ",
                    help=f"sample rate of the drive's position loop with --servo [Hz] (default {SERVO_RATE:g})")
    how = mj.add_mutually_exclusive_group()
    how.add_argument("--plugin", action="store_true", help="through the MuJoCo actuator plugin (default)")
    how.add_argument("--fmu", action="store_true", help="through reducer FMUs, interface coupling at "
                     "H = the timestep")
    mj.add_argument("--sweep", default=None, metavar="NAME=V1,V2,...", help="run the scenario at each value of "
                    "a reducer parameter (e.g. stiffness_scale), one Dask task each")
    mj.add_argument("--compare", default=None, metavar="MODEL1,MODEL2,...", help="run the scenario once per "
                    "reducer (names, catalogue units, plugin model files), each on every --joint (given "
                    "without =MODEL); a table and, with --plot, one figure per joint")
    mj.add_argument("--scheduler", default=None, help="--sweep: a Dask scheduler's address (default: a "
                    "LocalCluster on this machine)")
    mj.add_argument("--plot", type=Path, default=None, help="folder for the PNG plot")
    mj.add_argument("--json", action="store_true")
    mj.add_argument("--build-dir", type=Path, default=DEFAULT_BUILD)
    mj.set_defaults(func=cmd_mujoco)
    i = sub.add_parser("info", help="ratio, DOFs, stiffness, natural and mesh frequencies")
    i.add_argument("model")
    i.add_argument("--params", action="store_true", help="also every parameter's value (SI), unit and source")
    i.add_argument("--json", action="store_true")
    i.set_defaults(func=cmd_info)
    mo = sub.add_parser("modes", help="natural frequencies, damping ratios and mode families (Lin & Parker "
                        "for planetaries)")
    mo.add_argument("model")
    mo.add_argument("--set", action="append", metavar="NAME=VALUE",
                    help="a model parameter (SI), e.g. drive_mode=1 load_mode=1 for the test bench's layout")
    mo.add_argument("--json", action="store_true")
    mo.set_defaults(func=cmd_modes)
    t = sub.add_parser("testbench", help="run a built FMU through fmpy on a speed/brake bench")
    t.add_argument("model", help="reducer name or path to an .fmu")
    t.add_argument("--speed-rpm", type=float, default=None,
                   help="input speed (default: the reducer's bench, e.g. 1000 rpm; the DDR's 200 rpm)")
    t.add_argument("--load-nm", type=float, default=None,
                   help="brake torque (default: the reducer's bench, e.g. 30 N·m; the DDR's 200 N·m)")
    t.add_argument("--duration", type=float, default=1.0, help="simulated time [s]")
    t.add_argument("--dt", type=float, default=1e-4, help="communication step [s]")
    t.add_argument("--transient", type=float, default=None,
                   help="seconds discarded before analysis (default 40%% of the run)")
    t.add_argument("--start-loaded", type=int, choices=(0, 1, 2), default=None,
                   help="the FMU's start: 0 rigid assembly, 1 static equilibrium, 2 the periodic steady "
                   "state (default: the reducer's bench, the ring-plate's 2, the others' 1)")
    t.add_argument("--set", action="append", metavar="NAME=VALUE", help="a parameter of the FMU (SI; a native "
                   "FMU's tunables only, its physical parameters are built in)")
    t.add_argument("--json", action="store_true")
    t.add_argument("--matrix", action="store_true", help="run every speed x load of the paper's test "
                   "matrix (500-2000 rpm x 0-135 N·m, or --speeds/--loads) and print the table")
    t.add_argument("--speeds", type=float, nargs="+", default=None, help="matrix speeds [rpm]")
    t.add_argument("--loads", type=float, nargs="+", default=None, help="matrix loads [N·m]")
    t.add_argument("--plot", type=Path, default=None, help="folder for PNG plots")
    t.add_argument("--native", action="store_true", help="the reducer's native FMU (build-dir/native/, "
                   "from `reducer-fmu build --native`) instead of its Python FMU")
    t.add_argument("--build-dir", type=Path, default=DEFAULT_BUILD)
    t.set_defaults(func=cmd_testbench)
    ca = sub.add_parser("calibrate", help="fit bounded physical parameters to bench measurements "
                        "(scipy least_squares, simulations as Dask tasks), with held-out validation")
    ca.add_argument("model", help="reducer name")
    ca.add_argument("--data", type=Path, required=True, help="CSV with speed_rpm, load_Nm and the measured column")
    ca.add_argument("--column", required=True, help="the measured column of --data")
    ca.add_argument("--quantity", required=True, help="te, or one of the reducer's outputs (e.g. housing2.ax)")
    ca.add_argument("--stat", default="pp", choices=("pp", "rms"))
    ca.add_argument("--fit", nargs="+", required=True, metavar="NAME",
                    help="parameters to fit (bounded): the model's, or the channel's bandwidth [Hz]")
    ca.add_argument("--holdout", default=None, metavar="COLUMN=V1,V2",
                    help="conditions to predict, not fit (speed_rpm=... or load_Nm=...)")
    ca.add_argument("--drop", action="append", metavar="COLUMN=V1,V2", help="conditions to leave out")
    ca.add_argument("--set", action="append", metavar="NAME=VALUE", help="hold a model parameter (SI)")
    ca.add_argument("--duration", type=float, default=0.2, help="simulated time per condition [s]")
    ca.add_argument("--transient", type=float, default=0.05, help="seconds discarded before the statistic")
    ca.add_argument("--tol", type=float, default=None, help="integrator tolerance (default: the reducer's)")
    ca.add_argument("--bandwidth", type=float, default=None, metavar="HZ",
                    help="sensor bandwidth: 2nd-order low-pass corner [Hz] (default: flat)")
    ca.add_argument("--sample-rate", type=float, default=None, metavar="HZ",
                    help="sampling rate of the bench channel [Hz], a whole divisor of the 10 kHz step rate "
                         "(default: every step)")
    ca.add_argument("--start", action="append", metavar="NAME=VALUE",
                    help="starting value of a fitted parameter (SI; default: its preset)")
    ca.add_argument("--bounds", action="append", metavar="NAME=LO,HI",
                    help="fit bounds narrower than a parameter's range (needed where it is open-ended)")
    ca.add_argument("--at-load", action="append", metavar="NAME",
                    help="set this model parameter to each condition's load [N m] (1 N m at no load), "
                         "e.g. mg_torque_ref")
    ca.add_argument("--predict-stat", default=None, choices=("pp", "rms"),
                    help="after the fit, predict this statistic for every condition of --data (dropped "
                         "ones too) with the fitted values")
    ca.add_argument("--scheduler", default=None, help="Dask scheduler address, or 'serial' (default: a "
                    "LocalCluster over all cores)")
    ca.add_argument("--workers", type=int, default=None)
    ca.add_argument("--json", action="store_true")
    ca.add_argument("--plot", type=Path, default=None, help="folder for calibration.png")
    ca.set_defaults(func=cmd_calibrate)
    cw = sub.add_parser("counterweights", help="counterweight masses, radii and phases of the two-plane "
                        "balance (the ring-plate reducer)")
    cw.add_argument("model", help="reducer name (ringplate)")
    cw.add_argument("--speed-rpm", type=float, default=1500.0, help="input speed for the forces [rpm]")
    cw.add_argument("--set", action="append", metavar="NAME=VALUE", help="a model parameter (SI)")
    cw.add_argument("--json", action="store_true")
    cw.set_defaults(func=cmd_counterweights)
    r = sub.add_parser("ddr-ratios", help="compatible Double Differential Reducer tooth sets for a "
                       "target ratio, with the figures a designer chooses by")
    r.add_argument("--target", type=float, required=True, help="signed ratio w_in / w_out (|i| > 1)")
    r.add_argument("--min-teeth", type=int, default=12)
    r.add_argument("--max-teeth", type=int, default=70)
    r.add_argument("--tolerance", type=float, default=1e-3, help="largest relative ratio error")
    r.add_argument("--limit", type=int, default=20, help="how many sets to list")
    r.add_argument("--json", action="store_true")
    r.set_defaults(func=cmd_ddr_ratios)
    bf = sub.add_parser("bifurcation", help="bifurcation diagram of one mesh over a parameter, run "
                        "as Dask tasks (docs/nonlinear.md)")
    bf.add_argument("model", help="reducer name (see 'info') or 'ks' (Kahraman-Singh oscillator)")
    bf.add_argument("--mesh", default="12", help="mesh element, or the DDR's pair number (default 12)")
    bf.add_argument("--param", default="speed", help="'speed' (dimensionless speed excitation "
                    "Omega), 'load' (flange brake torque [N*m]; ks: F_m) or a model parameter (SI)")
    bf.add_argument("--from", dest="from_", type=float, required=True, help="first value")
    bf.add_argument("--to", type=float, required=True, help="last value")
    bf.add_argument("--points", type=int, default=50)
    bf.add_argument("--speed", type=float, default=None, help="Omega, when --param is not speed")
    bf.add_argument("--load", type=float, default=None, help="flange brake torque [N*m] (default: "
                    "the reducer's bench load; ks: F_m, default 0.1)")
    bf.add_argument("--set", action="append", metavar="NAME=VALUE", help="hold a model parameter (SI)")
    bf.add_argument("--x0", type=float, default=None, help="ks only: start displacement x/b")
    bf.add_argument("--continuation", action="store_true", help="each point starts from the "
                    "previous one's final state (sweep in the order --from -> --to)")
    bf.add_argument("--no-lyapunov", action="store_true", help="skip the Lyapunov exponent of "
                    "aperiodic points")
    bf.add_argument("--scheduler", default=None, help="Dask scheduler address (default: a "
                    "LocalCluster over every core; 'serial': this process)")
    bf.add_argument("--workers", type=int, default=None, help="LocalCluster worker processes")
    bf.add_argument("--json", action="store_true")
    bf.add_argument("--plot", type=Path, default=None, metavar="DIR", help="write bifurcation.png, "
                    ".csv and .json into DIR")
    bf.set_defaults(func=cmd_bifurcation)
    rs = sub.add_parser("response", help="steady response of one mesh at one speed: motion, "
                        "Lyapunov exponent, phase portrait, Poincaré section, spectrum")
    rs.add_argument("model", help="reducer name or 'ks'")
    rs.add_argument("--mesh", default="12")
    rs.add_argument("--speed", type=float, required=True, help="dimensionless speed excitation Omega")
    rs.add_argument("--load", type=float, default=None, help="flange brake torque [N*m] (ks: F_m)")
    rs.add_argument("--set", action="append", metavar="NAME=VALUE")
    rs.add_argument("--x0", type=float, default=None, help="ks only: start displacement x/b")
    rs.add_argument("--json", action="store_true")
    rs.add_argument("--plot", type=Path, default=None, metavar="DIR", help="write response.png into DIR")
    rs.set_defaults(func=cmd_response)
    d = sub.add_parser("demo", help="build + validate the FMUs, run the default studies, write "
                       "build/report/")
    d.add_argument("--build-dir", type=Path, default=DEFAULT_BUILD)
    d.add_argument("--rebuild", action="store_true", help="rebuild FMUs even if present")
    d.add_argument("--full", action="store_true", help="every leg scenario and sweep on every "
                   "reducer (default: all of them on the first reducer, the squat on the others)")
    d.set_defaults(func=cmd_demo)
    args = ap.parse_args(argv)
    try:
        return args.func(args)
    except (KeyError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:     # output piped into e.g. head: stop quietly (Python docs, signal)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
