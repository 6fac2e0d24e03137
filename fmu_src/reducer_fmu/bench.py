"""Test-bench runs of a built FMU through fmpy: speed source at the input,
brake at the output (the contract's drive_mode 1 / load_mode 1)."""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .analysis.signals import metrics, peaks, spectrum
from .progress import Progress
from .reducers.contract import brake_torque
from .units import ARCMIN, RPM

BENCH_OUTPUTS = ("tau_out", "phi_in", "w_in", "te", "tau_motor", "phi_load", "w_load", "overload")


def fmu_parameters(fmu_path) -> dict:
    """Start values of the FMU's parameters, from its modelDescription.xml
    (with the constants a native FMU bakes its physical parameters into)."""
    from fmpy import read_model_description
    return _parameters(read_model_description(str(fmu_path)))


BENCH_INPUTS = ("drive_mode", "load_mode", "w_in_ref", "tau_load")   # what the bench sets itself


def check_start_values(md, values: dict, fmu_name: str) -> None:
    """Each of ``values`` must be a parameter of the FMU whose model
    description is ``md`` (a native FMU's physical parameters are built in as
    constants) and not one of the bench's own inputs."""
    kind = {v.name: (v.causality, v.variability) for v in md.modelVariables}
    for name in values:
        if name in BENCH_INPUTS:
            raise ValueError(f"{name}: the bench sets {', '.join(BENCH_INPUTS)} itself "
                             "(speed_rpm, load_nm; --speed-rpm, --load-nm)")
        if name not in kind:
            raise ValueError(f"{name}: {fmu_name} has no variable {name!r}")
        if kind[name] == ("local", "constant"):
            raise ValueError(f"{name}: not a parameter of {fmu_name} (built in as a constant; rebuild it with "
                             f"`reducer-fmu build --native --set {name}=...`)")
        if kind[name][0] != "parameter":
            raise ValueError(f"{name}: not a parameter of {fmu_name}")


def _parameters(md) -> dict:
    out = {}
    for v in md.modelVariables:
        baked = v.causality == "local" and v.variability == "constant"
        if (v.causality in ("parameter", "calculatedParameter") or baked) and v.start is not None:
            out[v.name] = int(v.start) if v.type == "Integer" else float(v.start)
    return out


def run_fmu(fmu_path, *, start_values: dict, stop_time: float, dt: float, outputs=BENCH_OUTPUTS,
            progress: bool = True, label: str = "fmu"):
    """Simulate the FMU with fmpy (co-simulation, communication step ``dt``)
    and return fmpy's structured result array. Progress is printed to stderr
    for runs longer than a few seconds."""
    from fmpy import simulate_fmu
    bar = Progress(stop_time, label, after=3.0) if progress else None

    def step_finished(t, recorder):
        if bar:
            bar(t)
        return True

    try:
        res = simulate_fmu(str(fmu_path), validate=True, start_time=0.0, stop_time=stop_time,
                           output_interval=dt, start_values=start_values, output=list(outputs),
                           step_finished=step_finished)
    finally:
        if bar:
            bar.close()
    return res


@dataclass
class BenchResult:
    fmu: str
    speed_rpm: float
    load_nm: float
    dt: float
    t: np.ndarray
    w_in: np.ndarray
    w_load: np.ndarray
    tau_out: np.ndarray
    tau_motor: np.ndarray
    te: np.ndarray
    phi_load: np.ndarray
    steady: np.ndarray            # mask of the samples after the transient
    ratio: float
    excitations: list = field(default_factory=list)
    extra: dict = field(default_factory=dict)   # reducer-specific outputs (accelerometers) [SI]
    start_values: dict = field(default_factory=dict)   # the caller's start values, as given

    def summary(self) -> dict:
        k = self.steady
        te = metrics(self.te[k])
        tq = metrics(self.tau_out[k])
        w = metrics(self.w_load[k])
        sw = spectrum(self.w_load[k], self.dt)
        st = spectrum(self.tau_out[k], self.dt)
        return {
            "fmu": self.fmu, "speed_rpm": self.speed_rpm, "load_Nm": self.load_nm,
            "analysed_s": float(self.t[k][-1] - self.t[k][0]), "ratio": self.ratio,
            "mean_output_speed_rpm": w.mean / RPM,
            "kinematic_output_speed_rpm": self.speed_rpm / self.ratio,
            "mean_tau_out_Nm": tq.mean, "mean_tau_motor_Nm": float(self.tau_motor[k].mean()),
            "te_mean_arcmin": te.mean / ARCMIN, "te_pp_arcmin": te.pp / ARCMIN,
            "te_rms_arcmin": te.rms / ARCMIN,
            "tau_out_ripple_pp_Nm": tq.pp, "tau_out_ripple_rms_Nm": tq.rms,
            "output_speed_peaks": [{"f_Hz": f, "amp_rpm": a / RPM, "source": self.label(f, sw.df)}
                                   for f, a in peaks(sw, 5)],
            "tau_out_peaks": [{"f_Hz": f, "amp_Nm": a, "source": self.label(f, st.df)}
                              for f, a in peaks(st, 5)],
            "frequency_resolution_Hz": st.df,
            "dominant_output_velocity": self.dominant_output_velocity(),
            **self._extra_summary(),
        }

    def dominant_output_velocity(self) -> dict:
        """The output angular velocity as an encoder bench measures it: the
        sampled output angle differentiated (central differences), de-meaned,
        FFT (rectangular window, as a plain FFT of the record); the dominant
        component is the largest peak above 0 Hz. Amplitude in rad/s and rpm."""
        k = self.steady
        w = np.gradient(self.phi_load[k], self.dt)
        sp = spectrum(w, self.dt, window="rect")
        i = 1 + int(np.argmax(sp.amp[1:]))
        f, a = float(sp.f[i]), float(sp.amp[i])
        return {"f_Hz": f, "amp_rad_s": a, "amp_rpm": a / RPM, "source": self.label(f, sp.df),
                "resolution_Hz": sp.df}

    def _extra_summary(self) -> dict:
        """p-p, RMS and labelled spectrum peaks of every extra output, e.g.
        ``{"extra": {"housing2.ax": {"pp": ..., "rms": ..., "peaks": [...]}}}``."""
        if not self.extra:
            return {}
        k = self.steady
        out = {}
        for name, x in self.extra.items():
            mt = metrics(x[k])
            sp = spectrum(x[k], self.dt)
            out[name] = {"pp": mt.pp, "rms": mt.rms, "mean": mt.mean,
                         "peaks": [{"f_Hz": f, "amp": a, "source": self.label(f, sp.df)}
                                   for f, a in peaks(sp, 6)]}
        return {"extra": out}

    def label(self, f: float, df: float) -> str:
        """Name of the excitation within one bin of ``f``: a harmonic of one
        (up to 10x), else a modulation sideband a*f_i +- b*f_j (a, b <= 3) of two."""
        def h(k, name):
            return name if k == 1 else f"{k}x {name}"
        near = [(abs(f - k * fe), k, name) for name, fe in self.excitations for k in range(1, 11)
                if abs(f - k * fe) <= df]
        if near:                      # the closest harmonic (several can share a coarse bin)
            _, k, name = min(near, key=lambda c: (c[0], c[1]))
            return h(k, name)
        best = None   # the simplest combination (smallest a + b) wins
        for i, (n1, f1) in enumerate(self.excitations):
            for n2, f2 in self.excitations[i + 1:]:
                for a in range(1, 4):
                    for b in range(1, 4):
                        if best is not None and a + b >= best[0]:
                            continue
                        if abs(f - (a * f1 + b * f2)) <= df:
                            best = (a + b, f"{h(a, n1)} + {h(b, n2)}")
                        elif abs(f - abs(a * f1 - b * f2)) <= df and abs(a * f1 - b * f2) > df:
                            hi, lo = (h(a, n1), h(b, n2)) if a * f1 > b * f2 else (h(b, n2), h(a, n1))
                            best = (a + b, f"{hi} - {lo}")
        if best is not None:
            return best[1]
        return ""


def spec_of(fmu_path):
    """The registered reducer an FMU was built from (by its model identifier),
    or None for an FMU of the contract that this package does not know."""
    from fmpy import read_model_description
    from .reducers import get
    ident = read_model_description(str(fmu_path)).coSimulation.modelIdentifier
    try:
        return get(ident)
    except KeyError:
        return None


def excitations(spec, params: dict, speed_rpm: float) -> list:
    """[(name, f_Hz)] of the model's excitation orders at an input speed."""
    model = spec.build({k: v for k, v in params.items() if k in {p.name for p in spec.all_params}})
    f_in = abs(speed_rpm) / 60.0
    return [(e.label, e.order * f_in) for e in model.excitations if e.order > 0]


def testbench(fmu_path, *, speed_rpm: float | None = None, load_nm: float | None = None,
              duration: float, dt: float = 1e-4,
              transient: float | None = None, start_values: dict | None = None,
              progress: bool = True, label: str | None = None) -> BenchResult:
    """Run the FMU on the bench: input at ``speed_rpm``, brake ``load_nm`` on
    the output (default: the reducer's own bench, ``ReducerSpec.default_speed_rpm``
    and ``default_load_nm``; 1000 rpm, 30 N m for an FMU this package does not
    know); the first ``transient`` seconds (default 40 % of the run) are
    discarded from the metrics. The run starts as the reducer's bench does
    (``ReducerSpec.bench_start``: the static equilibrium, or the periodic
    steady state); ``start_values`` may set start_loaded and any other
    parameter of the FMU, not the bench's own inputs (:func:`check_start_values`
    refuses them by name). ``label`` names the
    run in the progress bar and the overload messages (default: the FMU's name)."""
    spec = spec_of(fmu_path)
    if speed_rpm is None:
        speed_rpm = spec.default_speed_rpm if spec is not None else 1000.0
    if load_nm is None:
        load_nm = spec.default_load_nm if spec is not None else 30.0
    for name, v, lo in (("duration", duration, 0.0), ("dt", dt, 0.0)):
        if not (math.isfinite(v) and v > lo):
            raise ValueError(f"{name} = {v!r} must be a finite number > {lo:g}")
    if not math.isfinite(speed_rpm) or not math.isfinite(load_nm):
        raise ValueError("speed_rpm and load_nm must be finite")
    transient = 0.4 * duration if transient is None else transient
    if not 0.0 <= transient < duration - 10 * dt:
        raise ValueError(f"transient = {transient!r} must be in [0, duration - 10*dt)")
    from fmpy import read_model_description
    md = read_model_description(str(fmu_path))
    check_start_values(md, start_values or {}, Path(fmu_path).name)
    params = _parameters(md)
    sv = {"start_loaded": spec.bench_start if spec is not None else 1}
    if spec is not None and spec.bench_J_load is not None:
        sv["J_load"] = spec.bench_J_load
    sv.update(start_values or {})
    sv.update({"drive_mode": 1, "load_mode": 1, "w_in_ref": speed_rpm * RPM,
               "tau_load": brake_torque(load_nm, speed_rpm, params.get("ratio", 1.0))})
    extra = tuple(spec.bench_outputs) if spec is not None else ()
    name = label or Path(fmu_path).stem
    res = run_fmu(fmu_path, start_values=sv, stop_time=duration, dt=dt, outputs=BENCH_OUTPUTS + extra,
                  label=f"{name} {speed_rpm:g} rpm {load_nm:g} N·m", progress=progress)
    params.update({k: v for k, v in sv.items() if k in params})
    ratio = params.get("ratio", float("nan"))
    t = res["time"]
    over = np.asarray(res["overload"]) != 0
    for window, kind in ((t >= transient, "warning"), (t < transient, "note")):
        hit = np.flatnonzero(over & window)
        if hit.size:   # in the start-up transient (excluded from the analysis) a note, else a warning
            where = "" if kind == "warning" else f" during the start-up transient (t < {transient:g} s)"
            print(f"{kind}: {name} {speed_rpm:g} rpm {load_nm:g} N·m: the reducer carried "
                  f"more than its peak_torque of {params.get('peak_torque', float('nan')):g} N·m "
                  f"(overload){where} from t = {t[hit[0]]:.4g} s in {hit.size} of {int(window.sum())} "
                  "samples", file=sys.stderr)
    exc = excitations(spec, params, speed_rpm) if spec is not None else []
    return BenchResult(str(fmu_path), speed_rpm, load_nm, dt, t, res["w_in"], res["w_load"],
                       res["tau_out"], res["tau_motor"], res["te"], res["phi_load"], t >= transient, ratio, exc,
                       {name: np.asarray(res[name], dtype=float) for name in extra}, dict(start_values or {}))


# the test matrix of Lin et al. 2025, Machines 13(3) 245: input speeds and loads, plus the rated 135 N m
PAPER_SPEEDS_RPM = (500.0, 1000.0, 1500.0, 2000.0)
PAPER_LOADS_NM = (0.0, 30.0, 50.0, 80.0, 100.0, 135.0)


def matrix(fmu_path, *, speeds_rpm=PAPER_SPEEDS_RPM, loads_nm=PAPER_LOADS_NM, duration: float,
           dt: float = 1e-4, transient: float | None = None, start_values: dict | None = None,
           progress: bool = True) -> list:
    """:func:`testbench` over every speed x load; returns the summaries
    (one dict per run, in speed-major order). Prints one line per run to
    stderr when ``progress``."""
    rows = []
    total = len(speeds_rpm) * len(loads_nm)
    t0 = time.perf_counter()
    for i, sp in enumerate(speeds_rpm):
        for j, ld in enumerate(loads_nm):
            r = testbench(fmu_path, speed_rpm=sp, load_nm=ld, duration=duration, dt=dt,
                          transient=transient, start_values=start_values, progress=False)
            s = r.summary()
            s.pop("tau_out_peaks", None)
            rows.append(s)
            if progress:
                k = i * len(loads_nm) + j + 1
                sys.stderr.write(f"matrix {k}/{total}: {sp:g} rpm {ld:g} N·m done, "
                                 f"{time.perf_counter() - t0:.0f} s\n")
    return rows
