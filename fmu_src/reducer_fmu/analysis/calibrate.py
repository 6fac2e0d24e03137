"""Calibration of uncertain model parameters against bench measurements, with
held-out validation (``reducer-fmu calibrate``, docs/calibration.md).

A condition is one bench case (input speed, brake torque) with one measured
number; the model predicts the same number from an engine bench run: the
reducer's own bench (speed source at the input, brake resisting the output,
its bench flywheel), started at the static equilibrium, and a statistic
(peak-to-peak or RMS) of one quantity over the run after its transient:
``te`` (the contract's TE [rad]) or any of the reducer's outputs (those with
``rate_of``, the housing accelerations, as the FMU reports them: the mean over
each communication step). The fit minimises the relative residuals
(predicted - measured) / measured with ``scipy.optimize.least_squares``
inside each parameter's allowed range, the conditions of each evaluation
running as Dask tasks; confidence intervals come from the Jacobian at the
solution (Gauss-Newton covariance, Student t). Only physical parameters are
fitted, never a factor on the output: the model's, and the bench channel's
sensor ``bandwidth`` (CHANNEL), which a paper seldom gives. Each condition's
prediction is checked for smoothness at the solution (``roughness``): one
that jumps under a 0.1 % change of the parameters (a rattling mesh, a chaotic
response) is flagged, because its Jacobian row, and with it every interval,
is noise. How measured and predicted values grow with speed
(``speed_exponents``) tells a missing mechanism from wrong values.
"""
from __future__ import annotations

import csv
import math
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from ..progress import Progress
from ..reducers.contract import engine_bench

STATS = ("pp", "rms")
ROUGH_STEP = 1e-3   # relative parameter step of the smoothness check, least_squares' diff_step
ROUGH_TOL = 0.01    # second difference [fraction of the measured value] above which a condition is rough
CHANNEL = ("bandwidth",)   # Bench fields --fit can name besides the model's parameters
CHANNEL_RANGE = (0.01, 0.99)   # chosen: default fit range of the bandwidth [fraction of the step's Nyquist
                               # frequency], inside the (0, 1) where the digital low-pass is defined


@dataclass(frozen=True)
class Condition:
    speed_rpm: float
    load_nm: float
    measured: float


@dataclass(frozen=True)
class Bench:
    """What the model predicts for a condition: ``stat`` of ``quantity`` over
    ``duration`` simulated seconds after ``transient``, communication step
    ``dt``, integrator tolerance ``tol`` (None: the reducer's default), seen
    through the bench channel's sensor ``bandwidth`` [Hz] and ``sample_rate``
    [Hz] (None: flat, every step; signals.acquisition). Parameters named in
    ``at_load`` take each condition's load [N m] (at least 1 N m), e.g. the
    planetary's mg_torque_ref: the tooth contact taken at the operating
    torque."""

    model: str
    quantity: str
    stat: str = "pp"
    duration: float = 0.2
    transient: float = 0.05
    dt: float = 1e-4
    tol: float | None = None
    values: tuple = ()            # fixed parameter overrides ((name, SI value), ...)
    bandwidth: float | None = None
    sample_rate: float | None = None
    at_load: tuple = ()           # parameters set to each condition's load [N m] (1 N m at no load)

    def __post_init__(self):
        if self.stat not in STATS:
            raise ValueError(f"stat = {self.stat!r}; allowed: {', '.join(STATS)}")
        for name, v, lo in (("duration", self.duration, 0.0), ("dt", self.dt, 0.0)):
            if not (math.isfinite(v) and v > lo):
                raise ValueError(f"{name} = {v!r} must be a finite number > {lo:g}")
        if not 0.0 <= self.transient < self.duration - 10 * self.dt:
            raise ValueError(f"transient = {self.transient!r} must be in [0, duration - 10 dt)")
        from .signals import acquisition
        acquisition(np.zeros(4), self.dt, bandwidth=self.bandwidth, sample_rate=self.sample_rate)


def read_conditions(path, column: str) -> list:
    """Conditions from a CSV file (lines starting with # are comments) with
    the columns speed_rpm, load_Nm and ``column`` (the measured number)."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(line for line in f if not line.lstrip().startswith("#")))
    if not rows:
        raise ValueError(f"{path}: no data rows")
    need = {"speed_rpm", "load_Nm", column}
    missing = need - set(rows[0])
    if missing:
        raise ValueError(f"{path}: missing column(s) {', '.join(sorted(missing))}; it has "
                         f"{', '.join(rows[0])}")
    out = []
    for i, r in enumerate(rows, start=2):
        try:
            c = Condition(float(r["speed_rpm"]), float(r["load_Nm"]), float(r[column]))
        except ValueError:
            raise ValueError(f"{path}: row {i} is not numeric: {r}") from None
        if not c.measured > 0:
            raise ValueError(f"{path}: row {i}: {column} = {c.measured!r} must be > 0 (relative residuals)")
        out.append(c)
    return out


def series(bench: Bench, fitted: dict, condition: Condition, quantities=None) -> dict:
    """Samples of each of ``quantities`` (default: ``bench.quantity``) after
    the transient of one engine bench run for ``condition`` with parameters
    ``fitted`` on top of ``bench.values``: name -> array (``te``, or reducer
    outputs; those with ``rate_of`` as the FMU reports them, the mean over the
    step), one value per communication step, or through the bench's sensor
    chain (``bench.bandwidth``, ``bench.sample_rate``): the filter runs from
    the start, the statistic's samples are those after the transient."""
    from .. import reducers
    from ..engine.equilibrium import NoEquilibrium
    from ..engine.simulate import step, transmission_error
    from .signals import acquisition
    spec = reducers.get(bench.model)
    fitted = dict(fitted)
    channel = {n: fitted.pop(n) for n in CHANNEL if n in fitted}
    if channel:
        bench = replace(bench, **channel)
    values = dict(bench.values)
    values.update(fitted)
    values.update({name: max(condition.load_nm, 1.0) for name in bench.at_load})
    try:
        m, st = engine_bench(spec, condition.speed_rpm, condition.load_nm, values)
    except NoEquilibrium as e:
        raise NoEquilibrium(f"{e} ({condition.speed_rpm:g} rpm, {condition.load_nm:g} N*m, {fitted})") from None
    tol = bench.tol or spec.default_tol
    outputs = {o.name: o for o in spec.outputs}
    names = list(quantities or [bench.quantity])
    for q in names:
        if q != "te" and q not in outputs:
            raise ValueError(f"quantity = {q!r}; {spec.name} has: te, {', '.join(outputs)}")
    rates = {q: outputs[q].rate_of for q in names if q != "te" and outputs[q].rate_of}
    prev = {q: r(m, st) for q, r in rates.items()}
    xs = {q: [] for q in names}
    for k in range(int(round(bench.duration / bench.dt))):
        if step(m, st, bench.dt, tol=tol):
            raise RuntimeError(f"{m.name}: simulation diverged at t = {st.t:.6g} s "
                               f"({condition.speed_rpm:g} rpm, {condition.load_nm:g} N*m, {fitted})")
        for q in names:
            if q in rates:                # as the FMU reports it: the mean over the step
                now = rates[q](m, st)
                x, prev[q] = (now - prev[q]) / bench.dt, now
            elif q == "te":
                x = transmission_error(m, st.y)
            else:
                x = outputs[q].value(m, st)
            xs[q].append(x)
    out = {}
    for q, v in xs.items():
        x, h = acquisition(v, bench.dt, bandwidth=bench.bandwidth, sample_rate=bench.sample_rate)
        t = h * np.arange(1, len(x) + 1)          # each sample at the end of its interval
        out[q] = x[t > bench.transient + 1e-12 * h]
    return out


def statistic(xs, stat: str) -> float:
    """Peak-to-peak (``pp``) or RMS about the mean (``rms``) of samples ``xs``."""
    if stat not in STATS:
        raise ValueError(f"stat = {stat!r}; allowed: {', '.join(STATS)}")
    xs = np.asarray(xs)
    return float(np.ptp(xs)) if stat == "pp" else float(np.sqrt(np.mean((xs - xs.mean()) ** 2)))


def predict(bench: Bench, fitted: dict, condition: Condition) -> float:
    """The model's number for one condition with parameters ``fitted`` on top
    of ``bench.values`` (an engine bench run)."""
    return statistic(series(bench, fitted, condition)[bench.quantity], bench.stat)


@dataclass
class Fit:
    """Result of :func:`calibrate` (SI values)."""

    names: list
    values: list
    stderr: list
    ci95: list                    # [(lo, hi)] per parameter
    start: list
    fitted_on: list               # [{speed_rpm, load_Nm, measured, predicted, rel_error}]
    held_out: list
    cost: float
    nfev: int
    status: str
    at_bound: list = field(default_factory=list)   # names that ended on a bound (interval not meaningful)
    bench: dict = field(default_factory=dict)      # the Bench, with a fitted channel parameter at its value

    @property
    def rough(self) -> list:
        """Conditions (fitted and held out) whose prediction is not smooth in
        the parameters at the solution (:func:`is_rough`)."""
        return [r for r in self.fitted_on + self.held_out if is_rough(r)]

    @property
    def held_out_mean_abs_rel_error(self) -> float | None:
        e = [abs(r["rel_error"]) for r in self.held_out]
        return float(np.mean(e)) if e else None

    @property
    def speed_exponents(self) -> list:
        """:func:`speed_exponents` of every condition, fitted and held out."""
        return speed_exponents(self.fitted_on + self.held_out)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["held_out_mean_abs_rel_error"] = self.held_out_mean_abs_rel_error
        d["rough"] = [{"speed_rpm": r["speed_rpm"], "load_Nm": r["load_Nm"]} for r in self.rough]
        d["speed_exponents"] = self.speed_exponents
        return d


def speed_exponents(rows) -> list:
    """How measured and predicted values grow with speed at each load: the
    least-squares slope n of ln(value) against ln(speed_rpm), value ~ speed^n,
    over the rows (of :class:`Fit`) of that load, for loads with two or more
    speeds. A model whose n differs from the bench's cannot match both ends of
    a speed range whatever its magnitudes, so this tells missing physics from
    wrong parameter values. Each also has the local exponents between
    consecutive speeds (``local_measured``, ``local_predicted``), which show
    where along the speed range the trends part.
    [{load_Nm, speeds, measured, predicted, local_measured, local_predicted}]"""
    out = []
    for load in sorted({r["load_Nm"] for r in rows}):
        at = sorted((r for r in rows if r["load_Nm"] == load), key=lambda r: r["speed_rpm"])
        ln_n = np.log([r["speed_rpm"] for r in at])
        if len(at) < 2 or np.ptp(ln_n) == 0 or min(min(r["measured"], r["predicted"]) for r in at) <= 0:
            continue
        ln_v = {k: np.log([r[k] for r in at]) for k in ("measured", "predicted")}
        out.append({"load_Nm": load, "speeds": len(at),
                    **{k: float(np.polyfit(ln_n, v, 1)[0]) for k, v in ln_v.items()},
                    **{f"local_{k}": [float(x) for x in np.diff(v) / np.diff(ln_n)] for k, v in ln_v.items()}})
    return out


def _bounds(spec, names, bounds=None, bench=None):
    """Fit bounds and default starts: each parameter's allowed range, or the
    narrower ``bounds[name] = (lo, hi)`` given inside it (needed where the
    range is open-ended, e.g. a bench inertia). The channel's ``bandwidth``
    may lie in (0, Nyquist) of ``bench.dt``, by default CHANNEL_RANGE of it,
    and starts at ``bench.bandwidth``."""
    table = {p.name: p for p in spec.all_params}
    bounds = dict(bounds or {})
    for n in bounds:
        if n not in names:
            raise ValueError(f"--bounds {n}: not among the fitted parameters ({', '.join(names)})")
    lo, hi, preset = [], [], []
    for n in names:
        if n in CHANNEL:
            nyquist = 0.5 / bench.dt
            a, b = bounds.get(n, (CHANNEL_RANGE[0] * nyquist, CHANNEL_RANGE[1] * nyquist))
            if not 0.0 < a < b < nyquist:
                raise ValueError(f"--bounds {n}={a:g},{b:g}: must satisfy 0 < lo < hi < {nyquist:g} Hz "
                                 f"(the Nyquist frequency of the {bench.dt:g} s step)")
            lo.append(a)
            hi.append(b)
            preset.append(getattr(bench, n))
            continue
        if n not in table:
            raise ValueError(f"--fit {n}: {spec.name} has no parameter {n!r} (nor is it a channel "
                             f"parameter: {', '.join(CHANNEL)})")
        p = table[n]
        if p.integer:
            raise ValueError(f"--fit {n}: an integer parameter cannot be fitted")
        a, b = bounds.get(n, (p.lo, p.hi))
        if n in bounds and not (p.lo <= a < b <= p.hi):
            raise ValueError(f"--bounds {n}={a:g},{b:g}: must satisfy {p.lo:g} <= lo < hi <= {p.hi:g}")
        if not (math.isfinite(a) and math.isfinite(b)):
            raise ValueError(f"--fit {n}: needs a bounded range, has [{p.lo}, {p.hi}]; give one with "
                             f"--bounds {n}=LO,HI")
        lo.append(a)
        hi.append(b)
        preset.append(p.default)
    return np.array(lo), np.array(hi), preset


def _rows(conditions, predicted, rough):
    return [{"speed_rpm": c.speed_rpm, "load_Nm": c.load_nm, "measured": c.measured, "predicted": p,
             "rel_error": (p - c.measured) / c.measured, "roughness": float(g)}
            for c, p, g in zip(conditions, predicted, rough)]


def is_rough(row: dict) -> bool:
    """Whether a row of :class:`Fit` (``fitted_on``, ``held_out``) has a
    prediction that is not smooth in the parameters (roughness > ROUGH_TOL)."""
    return row["roughness"] > ROUGH_TOL


def roughness(run, x, p_at_x, scale, lo, hi, conditions) -> np.ndarray:
    """Second difference |p(c + d) - 2 p(c) + p(c - d)| / measured of each
    condition's prediction p, along d = ROUGH_STEP * scale * (+1, -1, +1,
    ...) about c, the solution ``x`` moved inside the bounds by |d| (a
    parameter whose range is narrower than 2 |d| is not stepped).
    ``run(x, conditions)`` gives the predictions, ``p_at_x`` those at ``x``.
    A smooth prediction changes there by O(ROUGH_STEP^2) of itself; one above
    ROUGH_TOL jumps under that small a change, so a finite-difference
    Jacobian sees noise in it."""
    signs = np.where(np.arange(len(x)) % 2 == 0, 1.0, -1.0)
    d = ROUGH_STEP * np.asarray(scale) * signs
    d[hi - lo < 2.0 * np.abs(d)] = 0.0
    c = np.clip(x, lo + np.abs(d), hi - np.abs(d))
    p0 = np.asarray(p_at_x) if np.array_equal(c, x) else np.asarray(run(c, conditions))
    second = np.asarray(run(c + d, conditions)) - 2.0 * p0 + np.asarray(run(c - d, conditions))
    return np.abs(second) / np.array([cd.measured for cd in conditions])


def calibrate(bench: Bench, fit, conditions, *, held_out=(), start=None, bounds=None, scheduler=None,
              workers=None, progress: bool = True) -> Fit:
    """Fit parameters ``fit`` (names) to ``conditions``; predict ``held_out``.
    ``start``: starting values, in the order of ``fit`` or as {name: value}
    for some of them (the others, and all by default, from the presets; a
    bandwidth from ``bench.bandwidth``), each within its bounds (one on a
    bound is moved 1e-6 of the range inside, as least_squares needs); ``bounds``: {name: (lo, hi)} narrower than a
    parameter's range;
    ``scheduler``: None (embedded LocalCluster), "serial" or a Dask
    scheduler address."""

    from scipy.optimize import least_squares
    from scipy.stats import t as student_t

    from .. import reducers
    from .tasks import dask_client
    names = list(fit)
    if not names:
        raise ValueError("--fit: name at least one parameter")
    conditions = list(conditions)
    if len(conditions) <= len(names):
        raise ValueError(f"{len(conditions)} conditions for {len(names)} parameters: need more conditions "
                         "than parameters")
    spec = reducers.get(bench.model)
    lo, hi, preset = _bounds(spec, names, bounds, bench)
    if isinstance(start, dict):
        for n in start:
            if n not in names:
                raise ValueError(f"--start {n}: not among the fitted parameters ({', '.join(names)})")
        start = [start.get(n, v) for n, v in zip(names, preset)]
    start = list(start) if start is not None else preset
    if len(start) != len(names):
        raise ValueError(f"start: {len(start)} values for {len(names)} fitted parameters")
    for n, v in zip(names, start):
        if v is None:
            raise ValueError(f"--fit {n}: needs a start value: --start {n}=HZ or --{n} HZ")
    x0 = np.array(start, dtype=float)
    for n, v, a, b in zip(names, x0, lo, hi):
        if not a <= v <= b:
            raise ValueError(f"--start {n}={v:g}: outside the fit range [{a:g}, {b:g}]")
    span = hi - lo
    x0 = np.clip(x0, lo + 1e-6 * span, hi - 1e-6 * span)
    scale = np.maximum(np.abs(x0), 1e-3 * span)
    calls = {"n": 0}
    bar = Progress(None, "calibrate: evaluation", after=0.0) if progress else None

    def run_all(client, x, conds):
        fitted = dict(zip(names, map(float, x)))
        if client is None:
            return [predict(bench, fitted, c) for c in conds]
        futs = [client.submit(predict, bench, fitted, c, pure=False) for c in conds]
        return client.gather(futs)

    def with_client(client):
        def residuals(x):
            calls["n"] += 1
            pred = run_all(client, x, conditions)
            r = np.array([(p - c.measured) / c.measured for p, c in zip(pred, conditions)])
            if bar:
                bar(calls["n"], ", ".join(f"{n} = {v:.4g}" for n, v in zip(names, x))
                    + f", RMS relative residual {np.sqrt(np.mean(r ** 2)):.3g}")
            return r

        res = least_squares(residuals, x0, bounds=(lo, hi), x_scale=scale, diff_step=1e-3, xtol=1e-8,
                            ftol=1e-8)
        if bar:
            bar.close()
        m_, n_ = len(conditions), len(names)
        J = res.jac
        dof = m_ - n_
        s2 = 2.0 * res.cost / dof
        try:
            cov = s2 * np.linalg.inv(J.T @ J)
            se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
        except np.linalg.LinAlgError:
            se = np.full(n_, np.inf)
        tq = float(student_t.ppf(0.975, dof))
        every = conditions + list(held_out)
        pred = run_all(client, res.x, every)
        fitted_pred, held_pred = pred[:m_], pred[m_:]
        rough = roughness(lambda x, cs: run_all(client, x, cs), res.x, pred, scale, lo, hi, every)
        return Fit(names=names, values=[float(v) for v in res.x], stderr=[float(v) for v in se],
                   ci95=[(float(v - tq * e), float(v + tq * e)) for v, e in zip(res.x, se)],
                   start=[float(v) for v in x0], fitted_on=_rows(conditions, fitted_pred, rough[:m_]),
                   held_out=_rows(list(held_out), held_pred, rough[m_:]), cost=float(res.cost),
                   nfev=int(res.nfev),
                   status=str(res.message),
                   bench=asdict(replace(bench, **{n: float(v) for n, v in zip(names, res.x) if n in CHANNEL})),
                   at_bound=[n for n, v, a, b in zip(names, res.x, lo, hi) if v <= a + 1e-6 * (b - a)
                             or v >= b - 1e-6 * (b - a)])

    if scheduler == "serial":
        return with_client(None)
    with dask_client(scheduler, workers) as client:
        return with_client(client)


def split(conditions, holdout: str) -> tuple:
    """(fit set, held-out set) from ``COLUMN=V1,V2,...`` (speed_rpm or load_Nm)."""
    col, sep, vals = holdout.partition("=")
    if not sep or col not in ("speed_rpm", "load_Nm"):
        raise ValueError(f"--holdout {holdout!r}: expected speed_rpm=V1,V2 or load_Nm=V1,V2")
    try:
        held = {float(v) for v in vals.split(",") if v.strip()}
    except ValueError:
        raise ValueError(f"--holdout {holdout!r}: values must be numbers") from None
    key = (lambda c: c.speed_rpm) if col == "speed_rpm" else (lambda c: c.load_nm)
    fit_set = [c for c in conditions if key(c) not in held]
    held_set = [c for c in conditions if key(c) in held]
    if not held_set:
        raise ValueError(f"--holdout {holdout!r}: no condition has those values")
    return fit_set, held_set
