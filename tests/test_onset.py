"""The contact onset of a mesh with a helix slope deviation (engine/laws.py
onset): against the thin-slice model it stands for, its continuity, its
energy, the hard law as the width goes to zero, energy balance in a model,
and a reducer's static equilibrium beyond full face contact."""
import math

import numpy as np
import pytest
from helpers import orbit_rattle

from reducer_fmu import State, reducers, step
from reducer_fmu.engine import cosim
from reducer_fmu.engine import simulate as sim
from reducer_fmu.engine.builder import Curve, ModelBuilder
from reducer_fmu.engine.laws import curve_force, onset, onset_energy
from reducer_fmu.fmu.native import built_model_bytes
from reducer_fmu.reducers.contract import engine_bench
from reducer_fmu.reducers.tooth_contact import MicroGeometry, relative_force

W = 2e-6          # onset width [m], a helix slope deviation of ISO 1328-1 grade-5 size


def test_onset_is_the_thin_slice_model_of_a_helix_slope_deviation():
    """One contact line of full width whose separation grows linearly across
    the face by f_beta (tooth_contact's slice model, n slices): its force
    over k at approach delta from first contact is onset(delta - f/2, f), to
    the slice model's own resolution (its first contact is at the first
    slice's centre, f/(2n) late)."""
    delta = np.linspace(0.0, 3 * W, 61)
    law = np.array([onset(d - 0.5 * W, W)[0] for d in delta])
    for n in (100, 400):
        slices = relative_force(delta, [0.3], 1.0, 0.0, MicroGeometry(lead_slope=W), n_eta=n)[0]
        assert np.abs(slices - law).max() <= (1 + 1e-9) * W / (2 * n)
    assert law[-1] == pytest.approx(delta[-1] - 0.5 * W, rel=1e-15)     # the hard law's line beyond


def test_onset_force_and_stiffness_are_continuous_and_its_slope_is_the_derivative():
    x = np.linspace(-W, W, 4001)
    s, slope = np.array([onset(v, W) for v in x]).T
    h = 1e-12
    fd = np.array([(onset(v + h, W)[0] - onset(v - h, W)[0]) / (2 * h) for v in x])
    assert np.abs(fd - slope).max() < 1e-3
    assert np.all(np.diff(s) >= 0.0) and np.all(np.diff(slope) >= 0.0) and slope.min() == 0.0 and slope.max() == 1.0
    for edge in (-0.5 * W, 0.5 * W):           # C1 at first and at full face contact
        lo, hi = onset(edge * (1 - 1e-9) if edge > 0 else edge * (1 + 1e-9), W), onset(edge * (1 + 1e-9) if edge > 0
                                                                                      else edge * (1 - 1e-9), W)
        assert abs(lo[0] - hi[0]) < 1e-14 and abs(lo[1] - hi[1]) < 1e-8


def test_onset_energy_is_the_integral_of_the_force():
    k = 2e8
    x = np.linspace(-W, 2 * W, 301)
    h = 1e-12
    dE = np.array([(onset_energy(v + h, W, k) - onset_energy(v - h, W, k)) / (2 * h) for v in x])
    F = np.array([curve_force(onset(v, W)[0], k, k, k, math.inf, math.inf) for v in x])
    assert np.abs(dE - F).max() < 1e-6 * np.abs(F).max()
    assert onset_energy(-0.5 * W, W, k) == 0.0
    assert onset_energy(0.5 * W, W, k) == pytest.approx(k * W ** 2 / 6, rel=1e-14)   # k int u^2/(2w) du over w


@pytest.mark.parametrize("w", [4e-6, 1e-6, 2.5e-7])
def test_onset_departs_from_the_hard_law_by_w_over_8(w):
    """max |s - max(x, 0)| = w/8, at x = 0: the hard law is the limit w -> 0."""
    x = np.linspace(-w, w, 2001)
    dev = np.array([onset(v, w)[0] - max(v, 0.0) for v in x])
    assert np.abs(dev).max() == pytest.approx(w / 8, rel=1e-12)
    assert onset(0.3, 0.0) == (0.3, 1.0) and onset(-0.3, 0.0) == (0.0, 0.0)


def _linear_rattle(width: float, damping: float = 0.0):
    """Two wheels on a mesh with backlash, the driven one started faster."""
    b = ModelBuilder("linear-onset")
    a = b.body("a", 2e-4)
    c = b.body("c", 5e-4)
    el = b.element("mesh", [(a, 0.02, True), (c, -0.03, False)], Curve.linear(2e8), backlash=10e-6,
                   damping=damping, onset=width)
    model = b.compile(ports={"input": a, "flange": c}, ratio=1.5)
    st = State.initial(model)
    st.y[model.n_dof + a] = 10.0
    st.y[model.n_dof + c] = 10.0 / 1.5 * 1.02
    return model, st, el


@pytest.mark.parametrize("kind", ["orbit", "linear"])
def test_a_rattling_mesh_with_an_onset_keeps_its_energy(kind):
    """Without damping the onset is conservative: kinetic + potential energy
    (rc_energy with onset_energy) changes only by the sources' work; with
    damping the dissipated work closes the balance."""
    for damping in (0.0, 300.0):
        if kind == "orbit":
            model, st, el, th, _ = orbit_rattle(W, damping)
        else:
            model, st, el = _linear_rattle(W, damping)
        n = model.n_dof
        E0 = sim.total_energy(model, st)
        f_max = 0.0
        for _ in range(200):
            assert step(model, st, 1e-4, tol=1e-9) == 0
            f_max = max(f_max, abs(sim.probe(model, st).force[el]))
        W_src = st.y[2 * n:3 * n].sum()
        W_diss = st.y[3 * n]
        assert f_max > 10.0
        assert (W_diss > 0) == (damping > 0)
        dE = sim.total_energy(model, st) - E0
        assert dE + W_diss == pytest.approx(W_src, abs=1e-6 * max(abs(W_src), abs(E0)) + 1e-9)


def test_a_rattling_mesh_tends_to_the_hard_law_as_the_onset_narrows():
    """Two wheels rattling through their backlash: the driven wheel's angle
    after 20 ms of impacts converges to the hard contact's as the width
    halves, at least at first order (the law departs from it by w/8)."""
    ref_model, ref, el = _linear_rattle(0.0)
    hits = 0
    for _ in range(40):
        assert step(ref_model, ref, 5e-4, tol=1e-11) == 0
        hits += sim.probe(ref_model, ref).force[el] != 0.0
    assert hits > 0
    errs = []
    for w in (1e-6, 5e-7, 2.5e-7):
        model, st, _ = _linear_rattle(w)
        assert [step(model, st, 5e-4, tol=1e-11) for _ in range(40)] == [0] * 40
        errs.append(abs(st.y[1] - ref.y[1]))
    assert errs[1] < 0.5 * errs[0] and errs[2] < 0.5 * errs[1]


def test_beyond_full_face_contact_the_static_equilibrium_is_the_hard_laws():
    """At the planetary's bench load every mesh is past full face contact for
    a 2 um onset, where the law is the hard one's: the same equilibrium. At a
    light load the meshes carry it on part of the face: the reducer is
    softer there (more windup per N*m), though its flanks touch earlier."""
    spec = reducers.get("planetary")

    def windup(load, values=None):
        m, s = engine_bench(spec, 100.0, load, values)
        return m, s, s.y[m.ports["input"]] / m.ratio - s.y[m.ports["flange"]]

    m0, s0, _ = windup(200.0)
    m1, s1, _ = windup(200.0, {"helix_slope": W})
    meshes = [k for k, e in enumerate(m1.arrays.el_onset) if e > 0]
    p1 = sim.probe(m1, s1)
    assert min(abs(p1.deflection[k]) - m1.arrays.el_gap[k] for k in meshes) > 0.5 * W
    np.testing.assert_allclose(s1.y[:m1.n_dof], s0.y[:m0.n_dof], rtol=0, atol=1e-12)
    m1, s1, a1 = windup(2.0, {"helix_slope": W})
    p1 = sim.probe(m1, s1)
    assert min(abs(p1.deflection[k]) - m1.arrays.el_gap[k] for k in meshes) < 0.5 * W
    compliance = [(windup(2.5, v)[2] - windup(2.0, v)[2]) / 0.5 for v in (None, {"helix_slope": W})]
    assert compliance[1] > 1.2 * compliance[0] > 0


def test_an_onset_without_backlash_is_refused_by_name():
    b = ModelBuilder("bad")
    a, c = b.body("a", 1e-3), b.body("c", 1e-3)
    with pytest.raises(ValueError, match="mesh: onset = 2e-06 needs backlash > 0"):
        b.element("mesh", [(a, 0.02, True), (c, -0.02, False)], Curve.linear(1e8), onset=2e-6)
    with pytest.raises(ValueError, match="helix_slope"):
        reducers.get("ringplate").build({"helix_slope": 1e-3})


def test_the_layer_refuses_an_onset_beyond_a_crowned_curves_first_break_by_name():
    """helix_slope is tunable in the co-simulation layer; on a crowned
    planetary (stage-2 curves break at 87 nm) a 1 um onset would leave the
    first slope, and the start fails naming helix_slope, not some other
    variable."""
    spec = reducers.get("planetary")
    m = spec.build({"lead_crown_s2": 0.28e-6})
    log = []
    c = cosim.Cosim(cosim.CosimModel(built_model_bytes(spec, m, {"tolerance": 1e-5, "max_step": 0.0})),
                    lambda st, msg: log.append(msg))
    assert c.set(c.model.index["helix_slope"], 1e-6) == cosim.OK
    assert c.init() != cosim.OK
    assert any("helix_slope = 1e-06 m" in msg and "first break" in msg for msg in log), log
    ok = cosim.Cosim(cosim.CosimModel(built_model_bytes(spec, m, {"tolerance": 1e-5, "max_step": 0.0})))
    assert ok.set(ok.model.index["helix_slope"], 1e-7) == cosim.OK and ok.init() == cosim.OK


def test_the_testbench_sets_helix_slope_on_a_native_fmu_and_refuses_what_it_cannot_set(native_fmus):
    """bench.testbench's start values (`reducer-fmu testbench --set`): a
    native FMU's tunable helix_slope takes effect at light load, where the
    flanks now touch up to w/2 before the hard contact point (the lost
    motion shrinks, by less than w/2 over the half backlash of it); a
    built-in constant, a bench-owned input and an unknown name are refused
    by name, by check_start_values and by testbench itself."""
    from pathlib import Path

    from fmpy import read_model_description

    from reducer_fmu.bench import check_start_values, testbench
    fmu = Path(native_fmus["planetary"])
    md = read_model_description(str(fmu))
    w = 5e-6
    check_start_values(md, {"helix_slope": w}, fmu.name)
    te = [testbench(fmu, speed_rpm=500, load_nm=2, duration=0.05, start_values=v, progress=False)
          .summary()["te_mean_arcmin"] for v in ({}, {"helix_slope": w})]
    gap = reducers.get("planetary").build().arrays.el_gap.max()
    assert abs(te[1]) < abs(te[0]) and abs(te[0]) - abs(te[1]) < 0.5 * w / gap * abs(te[0])
    for name, msg in (("te_amp", "built in as a constant"), ("tau_load", "the bench sets"),
                      ("nope", "has no variable 'nope'")):
        with pytest.raises(ValueError, match=msg):
            check_start_values(md, {name: 1e-6}, fmu.name)
        with pytest.raises(ValueError, match=msg):
            testbench(fmu, duration=0.01, start_values={name: 1e-6}, progress=False)
