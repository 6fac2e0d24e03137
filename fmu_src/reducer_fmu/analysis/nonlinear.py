"""Nonlinear-dynamics toolkit: the steady response of a mesh, its Poincare
section, period, largest Lyapunov exponent and spectrum.

Works on any flow, an object with the methods of :class:`EngineFlow`
(``copy``, ``advance``, ``observe``, ``observe_rate``, ``phase``, ``vector``,
``with_vector`` and the attribute ``x_tol``): :class:`EngineFlow` for every
engine model (each reducer, the reference oscillators of :mod:`.oscillators`)
and :class:`OdeFlow` for a plain right-hand side. Units are the model's own (SI for
the reducers); :class:`MeshScaling` gives the dimensionless form (time by the
mesh natural frequency, displacement by half the backlash).

Criteria, stated once here and in docs/nonlinear.md:

- Poincare section: the state each time the mesh phase (from the actual gear
  angles) passes a multiple of 2 pi; the step lands on the predicted crossing
  and a first-order correction with the phase rate removes what is left.
- Same point: two section points coincide when they differ by less than
  ``rtol`` (1e-3) of the orbit's range or ``atol`` (10 times the integrator's
  error target on the mesh displacement; for v times the mesh frequency),
  in both x and v.
- Period p: the smallest p <= ``p_max`` with P[k+p] = P[k] for every k,
  counted in periods of the combined mesh excitation
  (:func:`excitation_periods`: 3 mesh-12 periods for the DDR, whose inner and
  outer meshes turn at 2:3), so period-1 means "repeats with the excitation".
- Transient: discarded in blocks of ``block`` section points (sampled 4 times
  per period to know the orbit's range) until two successive blocks have the
  same period and match point for point, or, after at least
  ``APERIODIC_BLOCKS`` blocks, for aperiodic motion until the two blocks'
  centroids differ by less than a quarter of their spread and their spreads
  by less than a third; after ``max_blocks`` the response is returned with
  ``settled = False``.
- Converging: an aperiodic block whose return distance |P[k+p] - P[k]| (at
  its most nearly periodic p) fell below 0.8 of the previous block's is
  still a transient; and when the kept window shows no period but a clearly
  negative Lyapunov exponent (below -3 standard errors), the transient goes
  on with periodic blocks only, up to ``max_blocks``.
- Chaos: no period found, and the largest Lyapunov exponent (two-trajectory
  method of Benettin et al., renormalised once per mesh period) is positive by
  more than three standard errors of its block means and more than 0.01 per
  mesh period. Neither: "aperiodic" (quasi-periodic or longer than p_max).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..engine.elements import combination_gradient, gradients
from ..engine.model import Model, State
from ..engine.simulate import DEFAULT_TOL, SimulationDiverged, accelerations, step
from .signals import spectrum

TWO_PI = 2.0 * math.pi
#: blocks before an aperiodic cloud may count as settled (chosen: a slow decay
#: must not pass for a stationary cloud after a few blocks)
APERIODIC_BLOCKS = 6


def find_mesh(model: Model, mesh: str) -> int:
    """Element index of mesh ``mesh`` (its name, or for the DDR the pair
    number, e.g. "12" for "mesh12"); only elements with a mesh phase count."""
    A = model.arrays
    meshes = [e for i, e in enumerate(model.element_names) if A.el_phase[i] >= 0]
    for name in (mesh, f"mesh{mesh}"):
        if name in meshes:
            return model.element_names.index(name)
    raise ValueError(f"mesh = {mesh!r} is not a mesh of {model.name}; allowed: {', '.join(meshes)}")


@dataclass(frozen=True)
class MeshScaling:
    """The dimensionless form of one mesh: tau = omega_n t, x = delta / b.

    ``stiffness`` is the mean mesh stiffness k [N/m, or N*m/rad for a
    torsional mesh]; ``mass`` the effective mass the mesh sees with every
    other free coordinate free, m_e = 1 / (g M^-1 g) over the gradient g of
    the mesh deflection (prescribed coordinates held); omega_n = sqrt(k/m_e)
    [rad/s]; ``length`` b the half backlash [m] (1 model unit if the mesh has
    none); ``phase_per_input`` the rigid mesh-phase rate per unit input speed
    (the mesh's tooth count relative to its carrier, per input turn).
    """

    mesh: str
    element: int
    stiffness: float
    mass: float
    omega_n: float
    length: float
    phase_per_input: float

    def omega(self, w_in: float) -> float:
        """Dimensionless speed excitation Omega = mesh frequency / omega_n at input speed w_in [rad/s]."""
        return abs(self.phase_per_input) * w_in / self.omega_n

    def input_speed(self, omega: float) -> float:
        """Input speed [rad/s] that gives dimensionless speed excitation ``omega``."""
        return omega * self.omega_n / abs(self.phase_per_input)

    def time(self, t):
        return np.asarray(t) * self.omega_n

    def displacement(self, x):
        return np.asarray(x) / self.length

    def velocity(self, v):
        return np.asarray(v) / (self.length * self.omega_n)

    def force(self, f):
        """Dimensionless force F / (k b) (the mean load F_m of the paper's form)."""
        return np.asarray(f) / (self.stiffness * self.length)


def mesh_scaling(model: Model, mesh: str) -> MeshScaling:
    A = model.arrays
    e = find_mesh(model, mesh)
    n = model.n_dof
    g = gradients(A, e, np.zeros(n))[0]
    free = A.prescribed == 0
    if A.mfull.shape[0] > 0:
        inv_m = float(g[free] @ A.minv[np.ix_(free, free)] @ g[free])
    else:
        inv_m = float(np.sum(g[free] ** 2 / A.mass[free]))
    if not inv_m > 0.0:
        raise ValueError(f"mesh {model.element_names[e]!r} has no free coordinate")
    k = float(A.el_k[e, 0])
    rate = combination_gradient(A, int(A.el_phase[e]), n) @ np.asarray(model.kinematics)
    kin_in = model.kinematics[model.ports["input"]]
    gap = float(A.el_gap[e])
    return MeshScaling(model.element_names[e], e, k, 1.0 / inv_m, math.sqrt(k * inv_m),
                       gap if gap > 0.0 else 1.0, float(rate / kin_in) if kin_in else 1.0)


def excitation_periods(model: Model, element: int, n_max: int = 12) -> int:
    """Mesh periods of ``element`` after which every mesh's phase is back where
    it was (rigid kinematics): the period of the combined mesh excitation seen
    on this mesh's section (the DDR's outer and inner meshes turn at 3:2, so
    3). 0 if no N <= ``n_max`` does it (incommensurate mesh frequencies)."""
    A = model.arrays
    n = model.n_dof
    kin = np.asarray(model.kinematics)
    ref = abs(combination_gradient(A, int(A.el_phase[element]), n) @ kin)
    rates = [abs(combination_gradient(A, int(c), n) @ kin) / ref for c in set(A.el_phase[A.el_phase >= 0].tolist())]
    for N in range(1, n_max + 1):
        if all(abs(N * r - round(N * r)) < 1e-9 * max(1.0, N * r) for r in rates):
            return N
    return 0


class EngineFlow:
    """An engine model as a flow: states are :class:`State`, the observable is
    mesh ``element``'s geometric deflection g.q + e0 (static TE left out: it
    depends on the mesh phase only, so it is the same at every section point)
    and its rate g.v; the phase is the mesh phase from the actual angles."""

    def __init__(self, model: Model, element: int, tol: float = DEFAULT_TOL):
        A = model.arrays
        self.model, self.tol = model, tol
        n = model.n_dof
        self.g = gradients(A, element, np.zeros(n))[0]
        self.e0 = float(A.el_e0[element])
        self.gp = combination_gradient(A, int(A.el_phase[element]), n)
        self.p0 = float(A.cmb_off[int(A.el_phase[element])])
        self.free = np.flatnonzero(A.prescribed == 0)
        self.zscale = np.concatenate([A.pos_scale[self.free], A.vel_scale[self.free]])
        # error target on the observable: each coordinate is held to tol * pos_scale
        self.x_tol = tol * float(np.sum(np.abs(self.g[self.free]) * A.pos_scale[self.free]))

    def copy(self, s: State) -> State:
        return s.copy()

    def advance(self, s: State, dt: float) -> State:
        status = step(self.model, s, dt, tol=self.tol)
        if status:
            raise SimulationDiverged(s.t, status, self.model.name)
        return s

    def observe(self, s: State):
        n = self.model.n_dof
        return float(self.g @ s.y[:n] + self.e0), float(self.g @ s.y[n:2 * n])

    def observe_rate(self, s: State) -> float:
        return float(self.g @ accelerations(self.model, s))

    def phase(self, s: State):
        n = self.model.n_dof
        return float(self.gp @ s.y[:n] + self.p0), float(self.gp @ s.y[n:2 * n])

    def vector(self, s: State) -> np.ndarray:
        n = self.model.n_dof
        return np.concatenate([s.y[self.free], s.y[n + self.free]]) / self.zscale

    def with_vector(self, s: State, z: np.ndarray) -> State:
        n = self.model.n_dof
        y = z * self.zscale
        s.y[self.free] = y[:self.free.size]
        s.y[n + self.free] = y[self.free.size:]
        return s


@dataclass
class OdeState:
    t: float
    y: np.ndarray


class OdeFlow:
    """A plain ODE y' = rhs(t, y), y = [x, v, ...], forced at angular
    frequency ``omega`` (phase = omega t), through scipy's DOP853."""

    def __init__(self, rhs, omega: float, *, rtol: float = 1e-10, atol: float = 1e-12):
        self.rhs, self.w, self.rtol, self.atol = rhs, omega, rtol, atol
        self.tol = rtol
        self.x_tol = 10 * atol

    def copy(self, s: OdeState) -> OdeState:
        return OdeState(s.t, s.y.copy())

    def advance(self, s: OdeState, dt: float) -> OdeState:
        from scipy.integrate import solve_ivp
        sol = solve_ivp(self.rhs, (s.t, s.t + dt), s.y, method="DOP853", rtol=self.rtol, atol=self.atol)
        if sol.status != 0 or not np.all(np.isfinite(sol.y[:, -1])):
            raise RuntimeError(f"ODE flow failed at t = {s.t:.9g}: {sol.message}")
        s.t, s.y = s.t + dt, sol.y[:, -1].copy()
        return s

    def observe(self, s):
        return float(s.y[0]), float(s.y[1])

    def observe_rate(self, s):
        return float(self.rhs(s.t, s.y)[1])

    def phase(self, s):
        return self.w * s.t, self.w

    def vector(self, s):
        return s.y.copy()

    def with_vector(self, s, z):
        s.y = np.array(z, dtype=float)
        return s


def _to_next_section(flow, s):
    """(time step [s], mesh phase) to the next multiple of 2 pi after the one
    ``s`` is nearest: the step is in (T/2, 3T/2], never a sliver after a section."""
    phi, w = flow.phase(s)
    if not w > 0.0:
        raise ValueError(f"mesh phase rate {w!r} must be > 0 (the mesh must turn forwards)")
    target = TWO_PI * (round(phi / TWO_PI) + 1.0)
    return (target - phi) / w, target


def _next_section(flow, s, sub: int = 1, record=None):
    """Advance ``s`` to the next crossing of the mesh phase through a multiple
    of 2 pi (in ``sub`` equal sub-steps, each sample passed to ``record``);
    returns the section point (x, v) and the period just completed [s]."""
    dt, target = _to_next_section(flow, s)
    for _ in range(sub):
        flow.advance(s, dt / sub)
        if record is not None:
            record(s)
    phi, w = flow.phase(s)
    x, v = flow.observe(s)
    d = (target - phi) / w      # left by elastic phase wobble: first-order correction
    if d != 0.0:
        x, v = x + v * d, v + flow.observe_rate(s) * d
    return x, v, dt


def same_points(a, b, atol_x, atol_v, rtol, span):
    return (np.all(np.abs(a[:, 0] - b[:, 0]) <= max(atol_x, rtol * span[0]))
            and np.all(np.abs(a[:, 1] - b[:, 1]) <= max(atol_v, rtol * span[1])))


def detect_period(points, *, atol_x: float, atol_v: float, rtol: float = 1e-3, span=None,
                  p_max: int = 8) -> int:
    """Smallest period p <= p_max of a sequence of section points [[x, v], ...]
    (P[k+p] equal to P[k] for all k, by the module's "same point" rule; the
    relative part is ``rtol`` times ``span`` = the orbit's (x, v) ranges,
    default the points' own); 0 if none. Needs at least 2 p_max points."""
    P = np.asarray(points, dtype=float)
    if P.ndim != 2 or P.shape[1] != 2 or len(P) < 2 * p_max:
        raise ValueError(f"detect_period needs >= {2 * p_max} points [[x, v], ...], got shape {P.shape}")
    return _period(P, atol_x, atol_v, rtol, np.ptp(P, axis=0) if span is None else span, p_max)


def _period(P, atol_x, atol_v, rtol, span, p_max):
    for p in range(1, p_max + 1):
        if same_points(P[p:], P[:-p], atol_x, atol_v, rtol, span):
            return p
    return 0


def distinct_points(points, *, atol_x: float, atol_v: float, rtol: float = 1e-3, span=None) -> int:
    """Number of distinct section points (greedy clustering by the same-point rule)."""
    P = np.asarray(points, dtype=float)
    span = np.ptp(P, axis=0) if span is None else span
    tx, tv = max(atol_x, rtol * span[0]), max(atol_v, rtol * span[1])
    reps = []
    for x, v in P:
        if not any(abs(x - a) <= tx and abs(v - b) <= tv for a, b in reps):
            reps.append((x, v))
    return len(reps)


@dataclass
class Lyapunov:
    per_period: float      # largest exponent times the mesh period (growth per mesh period)
    stderr: float          # standard error of per_period from block means
    per_second: float      # [1/s] in the model's time unit
    n_periods: int

    @property
    def chaotic(self) -> bool:
        return self.per_period > max(3.0 * self.stderr, 0.01)

    @property
    def contracting(self) -> bool:
        """Clearly negative: nearby states converge, so the attractor is periodic."""
        return self.per_period < -max(3.0 * self.stderr, 1e-3)


def largest_lyapunov(flow, s, *, n: int = 128, d0: float | None = None, seed: int = 0,
                     base: int = 1) -> Lyapunov:
    """Largest Lyapunov exponent by two nearby trajectories (Benettin et al.
    1980): the twin starts ``d0`` away in the flow's scaled coordinates
    (default 100 times the integrator's relative error target ``flow.tol``:
    close enough to stay linear, far enough that integration error does not
    pass for divergence),
    both advance one mesh period, the separation's growth is logged and the
    twin is put back to ``d0`` along it. ``n`` is rounded up to 8 blocks of
    whole excitation periods (``base`` mesh periods each), so the block
    means behind the standard error do not beat with the excitation. ``s``
    is advanced (not copied)."""
    n = 8 * base * max(1, -(-n // (8 * base)))
    d0 = 100.0 * flow.tol if d0 is None else d0
    rng = np.random.default_rng(seed)
    z = flow.vector(s)
    u = rng.normal(size=z.size)
    twin = flow.with_vector(flow.copy(s), z + d0 * u / np.linalg.norm(u))
    logs, total = [], 0.0
    for _ in range(n):
        dt, _ = _to_next_section(flow, s)
        flow.advance(s, dt)
        flow.advance(twin, dt)
        total += dt
        dz = flow.vector(twin) - flow.vector(s)
        d = float(np.linalg.norm(dz))
        if not (d > 0.0 and math.isfinite(d)):
            raise RuntimeError(f"Lyapunov twin separation became {d!r}")
        logs.append(math.log(d / d0))
        flow.with_vector(twin, flow.vector(s) + dz * (d0 / d))
    logs = np.array(logs)
    nb = 8
    blocks = logs[: len(logs) // nb * nb].reshape(nb, -1).mean(axis=1)
    period = total / n
    lam = float(logs.mean())
    return Lyapunov(lam, float(blocks.std(ddof=1) / math.sqrt(nb)), lam / period, n)


@dataclass
class Response:
    """Steady response of one mesh (model units; ``scaling`` converts)."""

    section: np.ndarray          # [k, 2] Poincare points (x, v) over the kept window
    t: np.ndarray                # dense samples over the kept window [s]
    x: np.ndarray
    v: np.ndarray
    period: int                  # in periods of the combined excitation, 1 ... p_max; 0: none found
    period_mesh: int             # in mesh periods (period * base, or a divisor of it)
    base: int                    # mesh periods per excitation period
    distinct: int                # distinct section points
    lyapunov: Lyapunov | None
    motion: str                  # "period-p" | "chaotic" | "aperiodic"
    transient_periods: int
    settled: bool
    mesh_period: float           # [s]
    criterion: str = field(default="")

    def spectrum(self):
        return spectrum(self.x, float(self.t[1] - self.t[0]))


def classify(period: int, lyap: Lyapunov | None) -> str:
    if period:
        return f"period-{period}"
    if lyap is not None and lyap.chaotic:
        return "chaotic"
    return "aperiodic"


def steady_response(flow, s, *, base: int = 1, block: int = 32, max_blocks: int = 40,
                    min_blocks: int = 2, keep: int = 64, samples: int = 32, p_max: int = 8,
                    rtol: float = 1e-3, lyapunov: bool = True, lyapunov_periods: int = 192) -> Response:
    """Discard the transient (module criterion), then record ``keep`` mesh
    periods at ``samples`` per period and classify the motion. ``base``: mesh
    periods per period of the combined excitation (:func:`excitation_periods`);
    periods are detected up to ``p_max`` excitation periods and reported in
    them (period-1 = the response repeats with the excitation); ``block`` and
    ``keep`` grow to at least 2 * p_max * base section points. ``s`` is
    advanced in place."""
    if not (isinstance(base, int) and base >= 1):
        raise ValueError(f"base = {base!r} must be a whole number >= 1")
    p_max = p_max * base
    block = max(block, 2 * p_max)
    keep = max(keep, 2 * p_max)
    atol_x = 10 * flow.x_tol
    n_blocks, aperiodic_ok = 0, True
    while True:
        n_blocks, settled = _discard_transient(flow, s, n_blocks, block, max_blocks, min_blocks,
                                               p_max, atol_x, rtol, aperiodic_ok)
        sec, ts, xs, vs, T = _record(flow, s, keep, samples)
        atol_v = atol_x * flow.phase(s)[1]
        span = np.array([np.ptp(xs), np.ptp(vs)])
        period_mesh = _period(sec, atol_x, atol_v, rtol, span, p_max)
        period = math.lcm(period_mesh, base) // base if period_mesh else 0
        lyap = (largest_lyapunov(flow, flow.copy(s), n=lyapunov_periods, base=base)
                if lyapunov and not period else None)
        if lyap is not None and lyap.contracting and n_blocks < max_blocks:
            aperiodic_ok = False     # a contracting cloud is a periodic orbit not reached yet
            continue
        break
    if lyap is not None and lyap.contracting:
        settled = False
    distinct = distinct_points(sec, atol_x=atol_x, atol_v=atol_v, rtol=rtol, span=span)
    return Response(sec, ts, xs, vs, period, period_mesh, base, distinct, lyap,
                    classify(period, lyap), n_blocks * block, settled, T,
                    criterion="period from distinct section points" + (
                        "; chaos from the largest Lyapunov exponent" if lyap is not None else ""))


def _discard_transient(flow, s, n_blocks, block, max_blocks, min_blocks, p_max, atol_x, rtol,
                       aperiodic_ok):
    """Advance ``s`` block by block until the module's transient criterion
    holds (aperiodic clouds only if ``aperiodic_ok``); returns (blocks used
    in all, settled)."""
    prev, prev_span, settled, first = None, None, False, n_blocks
    while n_blocks < max_blocks:
        xs_b = []
        pts = np.array([_next_section(flow, s, 4, lambda st: xs_b.append(flow.observe(st)))[:2]
                        for _ in range(block)])
        xs_b = np.array(xs_b)
        span = np.array([np.ptp(xs_b[:, 0]), np.ptp(xs_b[:, 1])])
        n_blocks += 1
        if prev is not None and n_blocks >= min_blocks:
            atol_v = atol_x * flow.phase(s)[1]
            p1 = _period(prev, atol_x, atol_v, rtol, prev_span, p_max)
            p2 = _period(pts, atol_x, atol_v, rtol, span, p_max)
            if p1 and p1 == p2:
                settled = same_points(pts, prev, atol_x, atol_v, rtol, span)
            elif (aperiodic_ok and not p1 and not p2
                  and n_blocks - first >= max(min_blocks, APERIODIC_BLOCKS)):
                c1, c2 = prev.mean(axis=0), pts.mean(axis=0)
                s1, s2 = np.ptp(prev, axis=0), np.ptp(pts, axis=0)
                settled = bool(np.all(np.abs(c2 - c1) <= 0.25 * np.maximum(s1, s2))
                               and np.all(s2 <= 1.33 * s1) and np.all(s1 <= 1.33 * s2)
                               and not _converging(prev, pts, span, p_max))
            if settled:
                break
        prev, prev_span = pts, span
    return n_blocks, settled


def _converging(prev, pts, span, p_max) -> bool:
    """Whether the block is closing in on a periodic orbit: for the p whose
    return distance |P[k+p] - P[k]| is smallest in this block, that distance
    fell below 0.8 of the previous block's (a slow decay, not a stationary
    cloud)."""
    sc = np.maximum(span, 1e-300)

    def ret(P, p):
        return float(np.mean(np.hypot(*((P[p:] - P[:-p]) / sc).T)))

    p = min(range(1, p_max + 1), key=lambda q: ret(pts, q))
    return ret(pts, p) < 0.8 * ret(prev, p)


def _record(flow, s, keep, samples):
    """``keep`` mesh periods at ``samples`` per period: (section points, t, x, v, last period)."""
    ts, xs, vs = [], [], []

    def record(st):
        x, v = flow.observe(st)
        ts.append(st.t)
        xs.append(x)
        vs.append(v)

    sec, T = [], 0.0
    for _ in range(keep):
        x, v, T = _next_section(flow, s, samples, record)
        sec.append((x, v))
    return np.array(sec), np.array(ts), np.array(xs), np.array(vs), T
