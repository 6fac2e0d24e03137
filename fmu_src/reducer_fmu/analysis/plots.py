"""PNG plots for bench runs (matplotlib, headless Agg backend)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .signals import phase_portrait, spectrum

from ..units import ARCMIN, RPM


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def bench_plots(res, out_dir, *, title: str, excitations=()) -> list:
    """Time series, spectra and phase portrait of a :class:`BenchResult`.
    Returns the written file paths."""
    plt = _plt()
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
