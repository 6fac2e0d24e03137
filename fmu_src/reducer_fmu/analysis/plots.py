"""PNG plots for bench runs (matplotlib, headless Agg backend)."""
from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np

from .calibrate import is_rough
from .signals import phase_portrait, spectrum

from ..units import ARCMIN, RPM


def pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def bench_plots(res, out_dir, *, title: str, excitations=()) -> list:
    """Time series, spectra and phase portrait of a :class:`BenchResult`.
    Returns the written file paths."""
    plt = pyplot()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t, k = res.t, res.steady
    files = []
    grouped = {}
    for name, f in excitations:  # one label per distinct frequency
        grouped.setdefault(round(f, 6), []).append(name)
    excitations = [(" / ".join(v), f) for f, v in sorted(grouped.items())]

    fig, ax = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    ax[0].plot(t, res.w_load / RPM, lw=0.8)
    ax[0].set_ylabel("output speed [rpm]")
    ax[1].plot(t, res.tau_out, lw=0.8)
    ax[1].set_ylabel("tau_out [N·m]")
    ax[2].plot(t, res.te / ARCMIN, lw=0.8)
    ax[2].set_ylabel("TE [arcmin]")
    ax[2].set_xlabel("time [s]")
    for a in ax:
        a.axvspan(t[0], t[k][0], color="0.9", zorder=-1)
        a.grid(alpha=0.3)
    ax[0].set_title(f"{title} — shaded: discarded transient")
    fig.tight_layout()
    files.append(out_dir / "time_series.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(2, 1, figsize=(9, 6))
    for a, sig, lab in ((ax[0], res.w_load[k] / RPM, "output speed [rpm]"),
                        (ax[1], res.tau_out[k], "tau_out [N·m]")):
        s = spectrum(sig, res.dt)
        a.semilogy(s.f, s.amp + 1e-300, lw=0.8)
        a.set_ylabel(f"|{lab}|")
        fmax = s.f[-1]
        for name, f in excitations:
            if 0 < f < fmax:
                a.axvline(f, color="r", ls=":", lw=0.8)
                a.text(f, a.get_ylim()[1], name, rotation=90, va="top", fontsize=7, color="r")
        a.grid(alpha=0.3, which="both")
        a.set_xlim(0, min(fmax, 5 * max([f for _, f in excitations] or [fmax / 5])))
    ax[1].set_xlabel("frequency [Hz]")
    ax[0].set_title(f"{title} — spectra of the steady part")
    fig.tight_layout()
    files.append(out_dir / "spectrum.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)

    x, v = phase_portrait(res.te[k], res.dt)
    fig, ax = plt.subplots(figsize=(6, 5))
    ax.plot(x / ARCMIN, v / ARCMIN, lw=0.5)
    ax.set_xlabel("transmission error [arcmin]")
    ax.set_ylabel("d(TE)/dt [arcmin/s]")
    ax.set_title(f"{title} — phase portrait")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    files.append(out_dir / "phase_portrait.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)
    return [str(f) for f in files]


MOTION_COLOURS = {"chaotic": "tab:red", "aperiodic": "tab:orange"}


def bifurcation_plot(points, path, *, xlabel: str, title: str):
    """Bifurcation diagram (dimensionless section displacement against the swept
    value, coloured by the detected motion) over the largest Lyapunov
    exponent per mesh period. ``points``: :class:`~reducer_fmu.analysis.sweep.Point` list."""
    plt = pyplot()
    fig, ax = plt.subplots(2, 1, figsize=(9, 7), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    seen = set()
    for p in points:
        c = MOTION_COLOURS.get(p.motion, "tab:blue" if p.period == 1 else "tab:green")
        kind = p.motion if p.motion in MOTION_COLOURS else ("period-1" if p.period == 1 else "period-n")
        ax[0].plot([p.value] * len(p.x_section), p.x_section, ".", ms=1.5, color=c,
                   label=None if kind in seen else kind)
        seen.add(kind)
    ax[0].set_ylabel("Poincaré section x / b")
    ax[0].legend(loc="best", markerscale=6, fontsize=8)
    ax[0].set_title(title)
    ly = [(p.value, p.lyapunov) for p in points if p.lyapunov is not None]
    if ly:
        ax[1].plot(*zip(*ly), "o", ms=3, color="tab:red")
    ax[1].axhline(0.0, color="k", lw=0.6)
    ax[1].set_ylabel("λ per mesh period")
    ax[1].set_xlabel(xlabel)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return str(path)


def response_plots(t, x, v, section, spec, path, *, title: str):
    """Time trace, phase portrait with its Poincaré points, and amplitude
    spectrum of one steady mesh response (dimensionless: tau, x / b, x' / (b omega_n))."""
    plt = pyplot()
    fig, ax = plt.subplots(2, 2, figsize=(10, 7))
    ax[0, 0].plot(t - t[0], x, lw=0.7)
    ax[0, 0].set_xlabel("τ = ω_n t")
    ax[0, 0].set_ylabel("x / b")
    ax[0, 1].plot(x, v, lw=0.5)
    ax[0, 1].plot(section[:, 0], section[:, 1], "r.", ms=4)
    ax[0, 1].set_xlabel("x / b")
    ax[0, 1].set_ylabel("x' / (b ω_n)")
    ax[0, 1].set_title("phase portrait, Poincaré points red")
    ax[1, 0].plot(section[:, 0], section[:, 1], ".", ms=3)
    ax[1, 0].set_xlabel("x / b")
    ax[1, 0].set_ylabel("x' / (b ω_n)")
    ax[1, 0].set_title("Poincaré section (mesh phase)")
    ax[1, 1].semilogy(spec.f, np.maximum(spec.amp, 1e-12), lw=0.7)
    ax[1, 1].set_xlabel("frequency / mesh frequency")
    ax[1, 1].set_ylabel("amplitude [b]")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return str(path)


def calibration_plot(fit, out_dir, *, title: str) -> list:
    """Measured against predicted per condition (fitted and held out) of a
    calibration :class:`~reducer_fmu.analysis.calibrate.Fit`; rough
    conditions (``Fit.rough``) crossed out in red; and where a load has two
    or more speeds (``Fit.speed_exponents``), both against speed on log-log
    axes, one colour a load, with the growth exponents in the legend."""
    plt = pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    trends = fit.speed_exponents
    fig, ax = plt.subplots(1, 3 if trends else 2, figsize=(16 if trends else 11, 4.5))
    for rows, mark, lab in ((fit.fitted_on, "o", "fitted on"), (fit.held_out, "s", "held out")):
        if not rows:
            continue
        m = [r["measured"] for r in rows]
        p = [r["predicted"] for r in rows]
        ax[0].plot(m, p, mark, label=lab)
        ax[1].plot(range(len(rows)), [100 * r["rel_error"] for r in rows], mark, label=lab)
        rough = [(k, r) for k, r in enumerate(rows) if is_rough(r)]
        if rough:
            kw = dict(color="red", ms=10, ls="none", label=f"rough ({lab})")
            ax[0].plot([r["measured"] for _, r in rough], [r["predicted"] for _, r in rough], "x", **kw)
            ax[1].plot([k for k, _ in rough], [100 * r["rel_error"] for _, r in rough], "x", **kw)
    allv = [r[k] for r in fit.fitted_on + fit.held_out for k in ("measured", "predicted")]
    lo, hi = min(allv), max(allv)
    ax[0].plot([lo, hi], [lo, hi], "k-", lw=0.6)
    ax[0].set_xlabel("measured")
    ax[0].set_ylabel("predicted")
    ax[0].legend()
    ax[0].grid(alpha=0.3)
    ax[1].axhline(0.0, color="k", lw=0.6)
    ax[1].set_xlabel("condition (in file order, per set)")
    ax[1].set_ylabel("error [%]")
    ax[1].grid(alpha=0.3)
    ax[1].legend()
    if trends:
        every = fit.fitted_on + fit.held_out
        held = {(r["speed_rpm"], r["load_Nm"]) for r in fit.held_out}
        for k, q in enumerate(trends):
            at = sorted((r for r in every if r["load_Nm"] == q["load_Nm"]), key=lambda r: r["speed_rpm"])
            c = f"C{k}"
            ax[2].plot([r["speed_rpm"] for r in at], [r["predicted"] for r in at], "-", color=c,
                       label=f"{q['load_Nm']:g} N·m: predicted n = {q['predicted']:.2f}, measured {q['measured']:.2f}")
            for r in at:
                was_held = (r["speed_rpm"], r["load_Nm"]) in held
                ax[2].plot(r["speed_rpm"], r["measured"], "s" if was_held else "o", color=c,
                           mfc="none" if was_held else c)
        ax[2].set_xscale("log")
        ax[2].set_yscale("log")
        speeds = sorted({r["speed_rpm"] for r in every})
        ax[2].set_xticks(speeds, [f"{v:g}" for v in speeds])
        ax[2].minorticks_off()
        ax[2].set_xlabel("speed [rpm] (markers measured: filled fitted on, open held out)")
        ax[2].set_ylabel("value")
        ax[2].set_title("growth with speed, value ~ speed^n", fontsize=9)
        ax[2].grid(alpha=0.3, which="both")
        ax[2].legend(fontsize=7)
    fig.suptitle(textwrap.fill(title + ": " + ", ".join(f"{n} = {v:.4g}" for n, v in zip(fit.names, fit.values)),
                               160 if trends else 120), fontsize=10)
    fig.tight_layout()
    f = out / "calibration.png"
    fig.savefig(f, dpi=110)
    plt.close(fig)
    return [f]


def run_up_plot(path, *, speeds_rpm, curves: dict, measured=(), modes_hz=None, orders=None, title: str,
                ylabel: str) -> Path:
    """A run-up: ``curves`` (label -> values over ``speeds_rpm``) with the
    ``measured`` (speed [rpm], value) points on the left; on the right a
    Campbell diagram: each of ``modes_hz`` (label -> natural frequency [Hz])
    as a horizontal line, each of ``orders`` (label -> Hz per rpm) as a ray
    from the origin, the measured speeds as vertical lines."""
    plt = pyplot()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.8))
    for k, (lab, ys) in enumerate(curves.items()):
        ax[0].plot(speeds_rpm, ys, "-", color=f"C{k}", label=lab)
        if modes_hz and lab in modes_hz:
            ax[1].axhline(modes_hz[lab], color=f"C{k}", lw=1.2, label=f"{lab}: {modes_hz[lab]:.0f} Hz")
    if measured:
        ax[0].plot(*zip(*measured), "ks", ms=6, label="measured")
    ax[0].set_xlabel("input speed [rpm]")
    ax[0].set_ylabel(ylabel)
    ax[0].grid(alpha=0.3)
    ax[0].legend(fontsize=8)
    top = 1.6 * max(list((modes_hz or {}).values()) + [1.0])
    right = max(speeds_rpm)
    for lab, hz_per_rpm in (orders or {}).items():
        ax[1].plot([0.0, right], [0.0, hz_per_rpm * right], "k-", lw=0.5, alpha=0.6)
        if hz_per_rpm * right <= top:       # the ray leaves on the right: label it there
            ax[1].text(right, hz_per_rpm * right, lab, fontsize=7, ha="right", va="bottom")
        else:                               # on top: a vertical label under the edge
            ax[1].text(top / hz_per_rpm, top, lab, fontsize=6, ha="right", va="top", rotation=90)
    for sp in sorted({m[0] for m in measured}):
        ax[1].axvline(sp, color="k", ls=":", lw=0.8)
    ax[1].set_ylim(0.0, top)
    ax[1].set_xlim(0.0, max(speeds_rpm))
    ax[1].set_xlabel("input speed [rpm]")
    ax[1].set_ylabel("frequency [Hz]")
    ax[1].set_title("Campbell diagram: modes and mesh orders", fontsize=10)
    ax[1].legend(fontsize=7, loc="upper left")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
