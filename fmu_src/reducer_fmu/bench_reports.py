"""Reducer-specific bench figures, added to ``reducer-fmu testbench MODEL
--plot DIR``'s: ``BENCH_REPORTS[name](fmu_path, result, out_dir, title) ->
[files]``. The ring-plate's: mesh forces, bearing reactions and shaking
moments with and without counterweights, over two input revolutions."""
from __future__ import annotations

import math
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from .analysis.plots import pyplot
from .bench import fmu_parameters, testbench
from .reducers.ringplate_mechanism import phase_difference


def _series(res, name):
    return np.asarray(res.extra[name], dtype=float)


def _last_two_revolutions(res, rev):
    """Mask of the last two input revolutions of a bench result and the crank
    angle over them [deg], unwrapped and started within the first turn."""
    k = res.t >= res.t[-1] - 2 * rev
    ang = np.degrees(np.unwrap(_series(res, "crank_angle")[k]))
    return k, ang - 360.0 * math.floor(ang[0] / 360.0)


@contextmanager
def _without_counterweights(fmu_path, params: dict, start_values: dict):
    """(FMU, start values) of the bench run without counterweights: the same
    FMU with counterweights = 0 where it is a parameter (a Python FMU); for a
    native FMU, which builds it in, a temporary native twin built from the
    FMU's own values (its physical parameters and its layer settings, e.g.
    the tolerance) with counterweights = 0."""
    from fmpy import read_model_description
    md = read_model_description(str(fmu_path))
    var = {v.name: v for v in md.modelVariables}["counterweights"]
    if var.causality == "parameter":
        yield fmu_path, {**start_values, "counterweights": 0}
        return
    from .bench import spec_of
    from .fmu.native import build_native
    from .fmu.ports import layer_params
    spec = spec_of(fmu_path)
    names = {q.name for q in (*spec.all_params, *layer_params(spec))}
    values = {k: v for k, v in params.items() if k in names}
    values["counterweights"] = 0
    print(f"building a native {spec.fmu_name} without counterweights for the shaking-moment comparison",
          file=sys.stderr)
    with tempfile.TemporaryDirectory(prefix="reducer_fmu_bare_") as tmp:
        yield build_native(spec, tmp, values, fmi=2 if md.fmiVersion.startswith("2") else 3), start_values


def ringplate_report(fmu_path, res, out_dir, title: str) -> list:
    """Figures over the last two input revolutions of a bench result, plus a
    second bench run without counterweights for the shaking moments."""
    plt = pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rev = 2 * math.pi / abs(res.w_in[-1]) if res.w_in[-1] else 0.0
    k, ang = _last_two_revolutions(res, rev)
    p = fmu_parameters(fmu_path)
    phase2 = math.degrees(phase_difference(p["z2"], p["phase_teeth"]))
    files = []

    def dead_lines(ax):
        """Plate 1's dead points (solid) and plate 2's (dashed)."""
        for a0 in np.arange(0.0, ang[-1] + 180.0, 180.0):
            for d, ls in ((a0, "-"), (a0 + 180.0 - phase2, "--")):
                if ang[0] <= d <= ang[-1]:
                    ax.axvline(d, color="0.5", lw=0.6, ls=ls)

    def save(fig, ax, name, marks=True):
        for a in ax:
            if marks:
                dead_lines(a)
            a.grid(alpha=0.3)
        ax[-1].set_xlabel("input crank angle [deg]")
        fig.tight_layout()
        files.append(out / name)
        fig.savefig(files[-1], dpi=110)
        plt.close(fig)

    fig, ax = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    for name, lab in (("mesh1.F", "plate 1"), ("mesh2.F", "plate 2")):
        ax[0].plot(ang, _series(res, name)[k] / 1e3, lw=0.7, label=lab)
    ax[0].set_ylabel("mesh force [kN]")
    ax[0].legend(loc="upper right")
    ax[0].set_title(f"{title}: mesh forces; dead points of plate 1 (solid) and plate 2 (dashed)")
    ax[1].plot(ang, _series(res, "load_sharing")[k], lw=0.7)
    ax[1].set_ylabel("load-sharing factor")
    save(fig, ax, "mesh_forces.png")

    fig, ax = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    for n in ("in1", "in2", "s1", "s2"):
        ax[0].plot(ang, _series(res, f"ecc.{n}.F")[k] / 1e3, lw=0.7,
                   label=f"{'input' if n[0] == 'i' else 'support'} crank, plate {n[-1]}")
    ax[0].set_ylabel("eccentric bearing [kN]")
    ax[0].legend(loc="upper right", fontsize=8)
    ax[0].set_title(f"{title}: bearing reactions")
    for n in ("input_a", "input_b", "support_a", "support_b", "output_a", "output_b"):
        ax[1].plot(ang, _series(res, f"housing.{n}.F")[k] / 1e3, lw=0.7, label=n.replace("_", " "))
    ax[1].set_ylabel("housing bearing [kN]")
    ax[1].legend(loc="upper right", fontsize=8, ncol=3)
    save(fig, ax, "bearing_reactions.png")

    duration = float(res.t[-1] + res.dt)
    with _without_counterweights(fmu_path, p, res.start_values) as (bare_path, sv):
        bare = testbench(bare_path, speed_rpm=res.speed_rpm, load_nm=res.load_nm, duration=duration, dt=res.dt,
                         start_values=sv, progress=False,
                         label=f"{Path(fmu_path).stem} without counterweights (the shaking-moment comparison)")
    kb, ang_b = _last_two_revolutions(bare, rev)
    fig, ax = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    for a, comp in zip(ax, ("Mx", "My")):
        a.plot(ang, _series(res, f"shaking.{comp}")[k], lw=0.7, label="with counterweights")
        a.plot(ang_b, _series(bare, f"shaking.{comp}")[kb], lw=0.7, label="without")
        a.set_ylabel(f"shaking moment {comp} [N·m]")
    ax[0].legend(loc="upper right")
    ax[0].set_title(f"{title}: shaking moments on the housing")
    save(fig, ax, "shaking_moments.png", marks=False)
    return files


BENCH_REPORTS = {"ringplate": ringplate_report}
