"""The thin-slice tooth contact with flank micro-geometry against closed forms
(reducers/tooth_contact.py), and its use in the planetary's meshes."""
import math

import numpy as np
import pytest

from reducer_fmu.reducers.gear_geometry import contact_line_length, contact_line_ripple
from reducer_fmu.reducers.tooth_contact import MicroGeometry, crowned_mesh, no_load_te, relative_force

U = np.linspace(0.0, 1.0, 9, endpoint=False)


def test_unmodified_flanks_give_the_contact_line_stiffness():
    """No modification: F = k_mean L(u) delta with L the relative contact-line
    length, so the ripple is the contact-line ripple and there is no TE."""
    n_eta = 2000
    f = relative_force([1e-6, 3e-6], U, 1.6, 1.09, MicroGeometry(), n_eta=n_eta)
    L = contact_line_length(U, 1.6, 1.09)
    np.testing.assert_allclose(f[:, 0] / 1e-6, L, atol=2.0 / n_eta)
    np.testing.assert_allclose(f[:, 1], 3.0 * f[:, 0], rtol=1e-12)
    mc = crowned_mesh(1.5e8, 1.6, 1.09, MicroGeometry(), 3, 0.3, force_ref=90.0, n_u=256, n_eta=512)
    assert mc.curve.k == (1.5e8,) * 3 and mc.te == []
    for (n, a, ph), (n2, a2, ph2) in zip(mc.ripple, contact_line_ripple(1.6, 1.09, 3, 0.3)):
        assert n == n2 and a == pytest.approx(a2, rel=0.02)
        assert math.cos(ph - ph2) == pytest.approx(1.0, abs=1e-3)


@pytest.mark.parametrize("C", [2e-6, -1.5e-6])
def test_lead_crowning_on_one_full_line_has_the_closed_form(C):
    """One line of full width (spur, eps_alpha = 1): gap g(eta) = C (2 eta - 1)^2
    measured from first contact. Crowned (C > 0): F/k = (2/3) d^1.5 / sqrt(C)
    up to d = C, then d - C/3; hollow (C < 0, the ends touch first, gap
    |C| (1 - x^2), x = 2 eta - 1): the slices |x| >= x0 = sqrt(1 - d/|C|) are
    closed, F/k = (d - |C|)(1 - x0) + |C| (1 - x0^3)/3."""
    d = np.array([0.1, 0.5, 1.0, 1.5, 3.0]) * abs(C)
    f = relative_force(d, [0.37], 1.0, 0.0, MicroGeometry(lead_crown=C), n_eta=20000)[0]
    c = abs(C)
    if C > 0:
        exact = np.where(d < c, 2.0 / 3.0 * d ** 1.5 / math.sqrt(c), d - c / 3.0)
    else:
        # closed slices: |2 eta - 1| >= sqrt(1 - d/c); F/k = int (d - c + c x^2) dx / 2 over them, x = 2 eta - 1
        x0 = np.sqrt(np.clip(1.0 - d / c, 0.0, 1.0))
        exact = (d - c) * (1.0 - x0) + c * (1.0 - x0 ** 3) / 3.0
    np.testing.assert_allclose(f, exact, rtol=5e-3)      # 20000 slices


def test_helix_slope_on_one_full_line_has_the_closed_form():
    """A helix slope f across the face: gap f eta, F/k = d^2 / (2 f) up to
    d = f, then d - f/2."""
    fb = 1.2e-6
    d = np.array([0.2, 0.7, 1.0, 2.0]) * fb
    f = relative_force(d, [0.1], 1.0, 0.0, MicroGeometry(lead_slope=fb), n_eta=4000)[0]
    np.testing.assert_allclose(f, np.where(d < fb, d ** 2 / (2 * fb), d - fb / 2), rtol=2e-3)


def test_profile_crowning_gives_the_no_load_te_of_the_single_pair_zone():
    """Spur pair, eps_alpha = 1.5: while one pair is in contact (the middle
    half of the cycle) the no-load TE is that pair's separation
    C (2 xi / eps_alpha - 1)^2 at its place xi on the path; with two pairs the
    smaller one. Symmetric about the cycle's centre."""
    C, ea = 1.8e-6, 1.5
    u = np.linspace(0.0, 1.0, 41, endpoint=False)
    e0 = no_load_te(u, ea, 0.0, MicroGeometry(profile_crown=C))
    x = (u + 0.5 * (ea - 1.0)) % 1.0            # the line positions of contact_line_length
    cands = np.stack([x + k for k in (-1, 0, 1)])
    inside = (cands >= 0) & (cands <= ea)
    expect = np.where(inside, C * (2 * cands / ea - 1) ** 2, np.inf).min(axis=0)
    np.testing.assert_allclose(e0, expect, rtol=1e-12)
    np.testing.assert_allclose(e0[1:], e0[1:][::-1], rtol=1e-9)       # symmetric about u = 1/2


def test_the_mesh_law_stiffens_and_follows_the_slice_model():
    """crowned_mesh: the curve's slopes rise (a stiffening contact) to k_mean;
    its reported fit error is its largest deviation from the slice model's
    cycle mean over [0, full contact] relative to the force there; at the
    reference approach the mean force is force_ref within that error, the
    element's stiffness factor 1 + ripple follows the slice model's force over
    the mesh cycle (24 harmonics: within 2 %), and its TE is the no-load TE."""
    k, ea, eb = 1.5e8, 1.6, 1.09
    mg = MicroGeometry(profile_crown=1.8e-6, lead_crown=0.8e-6)
    mc = crowned_mesh(k, ea, eb, mg, 24, force_ref=150.0, n_u=96)
    k1, k2, k3 = mc.curve.k
    assert 0 < k1 < k2 < k3 == k
    u = np.arange(96) / 96
    d = np.linspace(0.0, mc.full_contact, 500)
    fbar = k * relative_force(d, u, ea, eb, mg).mean(axis=0)
    curve_f = np.array([mc.curve.force(x) for x in d])
    assert mc.fit_error < 0.05
    assert mc.fit_error == pytest.approx(np.abs(curve_f - fbar).max() / fbar[-1], abs=2e-3)
    assert mc.curve.deflection(150.0) == pytest.approx(mc.approach_ref, rel=1e-9)
    f = k * relative_force([mc.approach_ref], u, ea, eb, mg)[:, 0]
    assert abs(f.mean() / 150.0 - 1.0) < mc.fit_error * fbar[-1] / 150.0 + 1e-3
    psi = 2 * np.pi * u
    factor = 1.0 + sum(a * np.cos(n * psi + ph) for n, a, ph in mc.ripple)
    np.testing.assert_allclose(factor * f.mean(), f, rtol=0.02)
    e0 = no_load_te(u, ea, eb, mg)
    te = sum(a * np.sin(n * psi + ph) for n, a, ph in mc.te)
    np.testing.assert_allclose(te, -(e0 - e0.mean()), atol=0.05 * np.ptp(e0))


def test_bad_micro_geometry_is_refused_by_name():
    with pytest.raises(ValueError, match="lead_crown"):
        MicroGeometry(lead_crown=float("nan"))
    with pytest.raises(ValueError, match="profile_slope"):
        MicroGeometry(profile_slope=1e-3)


def test_a_crowned_planetary_mesh_stiffens_with_load():
    """Static equilibrium of the planetary with lead-crowned suns at 20 and
    80 N*m: the stage-1 sun meshes carry the lever-rule force (4x), their
    approach is the slice model's curve at that force, and it grows less than
    the force (a stiffening contact), where the unmodified mesh's grows 4x."""
    from reducer_fmu import reducers
    from reducer_fmu.reducers.contract import engine_bench
    from reducer_fmu.engine.codes import EL_DEFLECTION, EL_FORCE
    from reducer_fmu.reducers.planetary import _stage
    spec = reducers.get("planetary")
    base = {"te_amp": 0.0, "n_harmonics": 0, "backlash": 0.0}

    def mesh(values, load):
        from reducer_fmu.engine.simulate import step
        m, st = engine_bench(spec, 0.0, load, values)
        step(m, st, 1e-6)               # fills the element outputs (at rest: nothing moves)
        e = m.layout[0].meshes_sp[0]
        return m, st.el[e, EL_FORCE], st.el[e, EL_DEFLECTION]

    crowned = {**base, "lead_crown_s1": 3e-6}
    m, f20, d20 = mesh(crowned, 20.0)
    _, f80, d80 = mesh(crowned, 80.0)
    s1, _, _ = _stage(m.params, 1, False)
    assert f20 == pytest.approx(20.0 / 25.0 / (3 * s1.r_bs), rel=1e-3)
    assert f80 / f20 == pytest.approx(4.0, rel=1e-3)
    curve = crowned_mesh(s1.k_sp, s1.contact_ratio_sp, s1.overlap_sp, MicroGeometry(lead_crown=3e-6), 0,
                         force_ref=s1.force_ref).curve
    assert d20 == pytest.approx(curve.deflection(f20), rel=1e-6)
    assert d80 == pytest.approx(curve.deflection(f80), rel=1e-6)
    assert d80 / d20 < 0.8 * f80 / f20
    _, g20, e20 = mesh(base, 20.0)
    _, g80, e80 = mesh(base, 80.0)
    assert e80 / e20 == pytest.approx(g80 / g20, rel=1e-6)
