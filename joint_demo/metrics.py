"""Metrics of a co-simulation run: tracking, transmission error, torque
ripple, backlash impacts, residual oscillation."""
from __future__ import annotations


import numpy as np

from reducer_fmu.analysis.signals import peaks, spectrum

from reducer_fmu.units import ARCMIN


def _highpass(x, dt, f_cut):
    """x minus its moving average over one period of f_cut."""
    n = max(1, int(round(1.0 / (f_cut * dt))))
    kernel = np.ones(n) / n
    return x - np.convolve(x, kernel, mode="same")


def impacts(res, window_s: float = 0.005):
    """Entries from the backlash gap into contact: count, and the largest knee
    torque magnitude within ``window_s`` after an entry."""
    c = res.contact
    idx = np.flatnonzero((c[:-1] == 0) & (c[1:] != 0)) + 1
    w = max(1, int(round(window_s / res.H)))
    peak = max((float(np.abs(res.tau_knee[i:i + w]).max()) for i in idx), default=0.0)
    return int(len(idx)), peak


def run_metrics(res, ideal=None, f_ripple: float = 20.0) -> dict:
    """Summary numbers of a run (SI plus display units); ``ideal`` is the
    MuJoCo-only run of the same scenario for comparison."""
    dt = res.H
    e = res.knee_error
    n_imp, peak_imp = impacts(res)
    ripple = _highpass(res.tau_knee, dt, f_ripple)
    half = len(ripple) // 10
    sp = spectrum(ripple[half:-half] if len(ripple) > 20 * half > 0 else ripple, dt)
    last = res.t >= res.t[-1] - 0.5
    osc = _highpass(res.q["knee"], dt, 5.0)[last]
    m = {
        "knee_error_rms_rad": float(np.sqrt(np.mean(e ** 2))),
        "knee_error_max_rad": float(np.abs(e).max()),
        "knee_range_rad": float(res.q["knee"].max() - res.q["knee"].min()),
        "te_pp_arcmin": float((res.te.max() - res.te.min()) / ARCMIN),
        "te_rms_arcmin": float(np.sqrt(np.mean((res.te - res.te.mean()) ** 2)) / ARCMIN),
        "tau_knee_max_Nm": float(np.abs(res.tau_knee).max()),
        "tau_ripple_rms_Nm": float(np.sqrt(np.mean(ripple ** 2))),
        "tau_ripple_peaks": [{"f_Hz": f, "amp_Nm": a} for f, a in peaks(sp, 5, f_min=f_ripple)],
        "backlash_impacts": n_imp,
        "impact_peak_torque_Nm": peak_imp,
        "limit_cycle_pp_rad": float(osc.max() - osc.min()) if osc.size else 0.0,
        "real_time_factor": res.real_time_factor,
        "H_s": res.H,
    }
    if ideal is not None:
        qi = np.interp(res.t, ideal.t, ideal.q["knee"])
        d = res.q["knee"] - qi
        m["vs_ideal_rms_rad"] = float(np.sqrt(np.mean(d ** 2)))
        m["vs_ideal_max_rad"] = float(np.abs(d).max())
    return m
