"""The default study: each scenario on MuJoCo's ideal transmission and through
the reducer FMU, sweeping reducer stiffness, backlash and TE amplitude.
Writes PNG plots and returns the numbers for build/report/summary.json."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from .master import load_scenario, run
from .metrics import ARCMIN, run_metrics

SCENARIOS = ("squat", "swing", "drop")
STIFFNESS_SCALES = (0.25, 1.0, 4.0)
BACKLASH_ARCMIN = (0.0, 6.0, 12.0, 24.0)
TE_SCALES = (0.0, 1.0, 5.0)


def _sweeps(fmu_params: dict):
    K = {k: fmu_params[k] for k in ("K1", "K2", "K3")}
    te = {k: fmu_params[k] for k in ("te1_amp", "te2_amp")}
    out = []
    for s in STIFFNESS_SCALES:
        out.append(("stiffness", s, {k: v * s for k, v in K.items()}))
    for b in BACKLASH_ARCMIN:
        out.append(("backlash", b, {"backlash": b * ARCMIN}))
    for s in TE_SCALES:
        out.append(("te", s, {k: v * s for k, v in te.items()}))
    return out


def _run_advised(sc, fmu, overrides):
    """Run at the scenario's H, or at the advisor's H when the reducer is too
    stiff for it (rounded down to a whole fraction of the scenario step)."""
    res = run(sc, fmu=fmu, reducer=overrides)
    adv = res.advisor
    if adv and not adv["ok"]:
        H = sc["H"] / math.ceil(sc["H"] / adv["proposed_H"])
        res = run(sc, fmu=fmu, reducer=overrides, H=H)
    return res


def default_study(build_dir, report_dir, *, fmu_name: str = "CompactReducer.fmu",
                  progress: bool = True) -> dict:
    build_dir, report_dir = Path(build_dir), Path(report_dir)
    fmu = build_dir / fmu_name
    out_dir = report_dir / "leg"
    out_dir.mkdir(parents=True, exist_ok=True)
    from reducer_fmu.bench import fmu_parameters
    params = fmu_parameters(fmu)
    summary = {"fmu": str(fmu), "scenarios": {}}
    for name in SCENARIOS:
        sc = load_scenario(name)
        if progress:
            print(f"leg study: {name} ...", file=sys.stderr)
        ideal = run(sc)
        default = run(sc, fmu=fmu)
        entry = {"description": sc["description"], "ideal": run_metrics(ideal),
                 "reducer_default": run_metrics(default, ideal), "advisor": default.advisor,
                 "sweeps": {"stiffness": [], "backlash": [], "te": []}}
        traces = {"ideal": ideal, "reducer (default)": default}
        for kind, value, overrides in _sweeps(params):
            res = _run_advised(sc, fmu, overrides)
            mm = run_metrics(res, ideal)
            mm["value"] = value
            entry["sweeps"][kind].append(mm)
            if kind == "backlash" and value == BACKLASH_ARCMIN[-1]:
                traces[f"backlash {value:g} arcmin"] = res
            if kind == "stiffness" and value == STIFFNESS_SCALES[0]:
                traces[f"stiffness x{value:g}"] = res
        entry["plots"] = _plots(name, traces, entry, out_dir)
        summary["scenarios"][name] = entry
        rd, ri = entry["reducer_default"], entry["ideal"]
        print(f"  {name}: knee tracking RMS {math.degrees(ri['knee_error_rms_rad']):.3f} deg ideal, "
              f"{math.degrees(rd['knee_error_rms_rad']):.3f} deg through the reducer "
              f"({math.degrees(rd['vs_ideal_rms_rad']):.3f} deg apart); TE p-p {rd['te_pp_arcmin']:.2f} arcmin; "
              f"{rd['backlash_impacts']} backlash impacts, peak {rd['impact_peak_torque_Nm']:.1f} N·m; "
              f"{rd['real_time_factor']:.1f}x real time", file=sys.stderr)
    summary["render"] = render_strip(out_dir)
    (out_dir / "leg_summary.json").write_text(json.dumps(summary, indent=2, default=float))
    return summary


def _plots(name, traces, entry, out_dir, sweeps: bool = True) -> list:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    files = []
    fig, ax = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    ref = traces["ideal"]
    ax[0].plot(ref.t, ref.q_ref["knee"], "k--", lw=1, label="reference")
    for lab, r in traces.items():
        ax[0].plot(r.t, r.q["knee"], lw=0.9, label=lab)
        ax[1].plot(r.t, np.degrees(r.knee_error), lw=0.9, label=lab)
        ax[2].plot(r.t, r.tau_knee, lw=0.7, label=lab)
    ax[0].set_ylabel("knee [rad]")
    ax[1].set_ylabel("tracking error [deg]")
    ax[2].set_ylabel("knee torque [N·m]")
    ax[2].set_xlabel("time [s]")
    ax[0].legend(fontsize=7, ncol=2)
    ax[0].set_title(f"{name}: MuJoCo ideal transmission vs reducer FMU")
    for a in ax:
        a.grid(alpha=0.3)
    fig.tight_layout()
    files.append(out_dir / f"{name}_trajectories.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)

    if not sweeps:
        return [str(f) for f in files]
    fig, ax = plt.subplots(1, 3, figsize=(12, 3.8))
    for a, kind, xlabel in ((ax[0], "stiffness", "stiffness scale"), (ax[1], "backlash", "backlash [arcmin]"),
                            (ax[2], "te", "TE amplitude scale")):
        rows = entry["sweeps"][kind]
        x = [r["value"] for r in rows]
        a.plot(x, [np.degrees(r["knee_error_rms_rad"]) for r in rows], "o-", label="tracking RMS [deg]")
        a.plot(x, [np.degrees(r["vs_ideal_rms_rad"]) for r in rows], "s-", label="vs ideal RMS [deg]")
        a.axhline(np.degrees(entry["ideal"]["knee_error_rms_rad"]), color="k", ls=":", lw=1,
                  label="ideal tracking RMS")
        if kind == "backlash":
            b = a.twinx()
            b.plot(x, [r["impact_peak_torque_Nm"] for r in rows], "r^--", label="impact peak torque")
            b.set_ylabel("impact peak torque [N·m]", color="r")
            for xi, r in zip(x, rows):
                b.annotate(f"{r['backlash_impacts']} impacts", (xi, r["impact_peak_torque_Nm"]),
                           fontsize=6, color="r", textcoords="offset points", xytext=(3, -9))
        if kind == "stiffness":
            a.set_xscale("log")
        a.set_xlabel(xlabel)
        a.grid(alpha=0.3)
    ax[0].legend(fontsize=7)
    fig.suptitle(f"{name}: sweeps")
    fig.tight_layout()
    files.append(out_dir / f"{name}_sweeps.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)
    return [str(f) for f in files]


RENDER = r"""
import sys, numpy as np, mujoco
from joint_demo.leg import load, squat_pose
leg = load(knee="ideal")
r = mujoco.Renderer(leg.model, 240, 320)
d = leg.new_data()
frames = []
for k in (0.3, 0.6, 0.9, 1.2):
    h, kk, a, s = squat_pose(k)
    for j, v in (("hip", h), ("knee", kk), ("ankle", a), ("slide", s)):
        d.qpos[leg.qadr[j]] = v
    mujoco.mj_forward(leg.model, d)
    r.update_scene(d, camera="side")
    frames.append(r.render())
import matplotlib; matplotlib.use("Agg"); import matplotlib.pyplot as plt
plt.imsave(sys.argv[1], np.concatenate(frames, axis=1))
"""


def render_strip(out_dir) -> str:
    """A frame strip of the squat poses, if an offscreen OpenGL backend works."""
    path = Path(out_dir) / "squat_frames.png"
    tried = []
    for backend in ("egl", "osmesa"):
        env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
        p = subprocess.run([sys.executable, "-c", RENDER, str(path)], env=env, capture_output=True,
                           text=True, timeout=120)
        if p.returncode == 0 and path.exists():
            return f"rendered with MUJOCO_GL={backend}: {path}"
        tried.append(f"{backend}: {p.stderr.strip().splitlines()[-1] if p.stderr.strip() else 'failed'}")
    msg = "no offscreen OpenGL backend available, frame strip skipped (" + "; ".join(tried) + ")"
    print(msg, file=sys.stderr)
    return msg
