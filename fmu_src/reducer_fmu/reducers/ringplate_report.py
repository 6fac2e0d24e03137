"""Ring-plate reports: the counterweight table (``reducer-fmu counterweights
ringplate``) and the bench figures of ``reducer-fmu testbench ringplate
--plot DIR`` (mesh forces, bearing reactions, shaking moments with and
without counterweights, over two input revolutions)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..params import resolve
from ..units import RPM
from .base import CONTRACT_PARAMS


def balance(values: dict | None = None, speed_rpm: float = 1500.0) -> dict:
    """The two-plane balance of resolved parameters: each plate's rotating
    inertia force per crank at ``speed_rpm``, the four counterweights (SI and
    display units) and the resultant force and moment left on each crank."""
    from .ringplate import PARAMS, check, counterweight_set, phases
    p = resolve(PARAMS + CONTRACT_PARAMS, values)
    check(p)
    w = speed_rpm * RPM
    ph = phases(p)
    z_pl = (-p["s_plates"] / 2, p["s_plates"] / 2)
    m_k = 0.5 * p["m_plate"] + p["m_bearing"]
    forces = [{"plate": k + 1, "z_mm": 1e3 * z, "phase_deg": math.degrees(a), "mass_kg": m_k,
               "force_N": m_k * p["e"] * w * w} for k, (a, z) in enumerate(zip(ph, z_pl))]
    cws = counterweight_set(p)
    rows = [{"crank": c.crank, "plane": c.plane, "z_mm": 1e3 * c.z, "mass_kg": c.mass,
             "radius_mm": 1e3 * c.radius, "phase_deg": math.degrees(c.phase), "m_r_kg_mm": 1e3 * c.moment,
             "force_N": c.moment * w * w} for c in cws]
    residual = []
    for crank in ("input", "support"):
        F = sum(m_k * p["e"] * np.exp(1j * a) for a in ph) + \
            sum(c.moment * np.exp(1j * c.phase) for c in cws if c.crank == crank)
        M = sum(m_k * p["e"] * np.exp(1j * a) * z for a, z in zip(ph, z_pl)) + \
            sum(c.moment * np.exp(1j * c.phase) * c.z for c in cws if c.crank == crank)
        residual.append({"crank": crank, "force_N": abs(F) * w * w, "moment_Nm": abs(M) * w * w})
    return {"speed_rpm": speed_rpm, "phase_difference_deg": math.degrees(ph[1]),
            "inertia_forces_per_crank": forces, "counterweights": rows, "residual": residual}


def _series(res, name):
    return np.asarray(res.extra[name], dtype=float)


def _last_two_revolutions(res, rev):
    """Mask of the last two input revolutions of a bench result and the crank
    angle over them [deg], unwrapped and started within the first turn."""
    k = res.t >= res.t[-1] - 2 * rev
    ang = np.degrees(np.unwrap(_series(res, "crank_angle")[k]))
    return k, ang - 360.0 * math.floor(ang[0] / 360.0)


def bench_report(fmu_path, res, out_dir, title: str) -> list:
    """Figures over the last two input revolutions of a bench result, plus a
    second bench run without counterweights for the shaking moments."""
    from ..analysis.plots import _plt
    from ..bench import fmu_parameters, testbench
    from .ringplate_mechanism import phase_difference
    plt = _plt()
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
    bare = testbench(fmu_path, speed_rpm=res.speed_rpm, load_nm=res.load_nm, duration=duration, dt=res.dt,
                     start_values={"counterweights": 0}, progress=False)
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
