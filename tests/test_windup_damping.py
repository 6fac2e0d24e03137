"""The windup damper (reducers/base.py compile_with_windup_damper): a damper
across the reducer, on w_flange - w_input / ratio, set so that the two-mass
windup mode (the input side on the output stiffness, output held) gets
zeta_windup."""
import math

import pytest

from reducer_fmu import reducers
from reducer_fmu.engine.elements import friction_gradient
from reducer_fmu.engine.modes import damping_ratios, damping_shares, modes
from reducer_fmu.reducers.contract import coupling

MULTI = ["planetary", "ddr", "ringplate"]


@pytest.mark.parametrize("name", MULTI)
def test_the_windup_mode_gets_zeta_windup(name):
    """The lowest held-output mode's zeta rises by zeta_windup to 10 % (the
    two-mass estimate behind the coefficient: the mode is the input side
    swinging on the reducer's stiffness; its internal inertias and the
    element dampers' share make up the rest), and the windup damper gives
    that rise: its share of the mode's zeta times zeta is the same figure
    to 10 %."""
    spec = reducers.get(name)
    zeta_w = spec.build().params["zeta_windup"]
    first = {}
    for zw in (0.0, zeta_w):
        m = spec.build({"zeta_windup": zw})
        md = modes(m)
        k = next(i for i, f in enumerate(md.frequencies_hz) if f > 0)
        first[zw] = damping_ratios(m, md)[k]
        if zw:
            names, d = damping_shares(m, md)
            windup = d[names.index("windup"), k] * first[zw]
        else:
            assert "windup" not in m.friction_names
    assert first[zeta_w] - first[0.0] == pytest.approx(zeta_w, rel=0.1)
    assert windup == pytest.approx(zeta_w, rel=0.1)


@pytest.mark.parametrize("name", MULTI)
def test_the_windup_damper_carries_no_load_under_rigid_motion(name):
    """Its speed combination vanishes on the rigid kinematics, and its
    coefficient is zeta_windup x 2 sqrt(k J_in) of the contract's coupling
    (the model compiled without it)."""
    spec = reducers.get(name)
    m = spec.build({"drive_mode": 1, "load_mode": 1})
    r = m.friction_names.index("windup")
    g = friction_gradient(m.arrays, r)
    assert g @ m.kinematics == pytest.approx(0.0, abs=1e-12)
    cp = coupling(spec.build({"drive_mode": 1, "load_mode": 1, "zeta_windup": 0.0}))
    expected = m.params["zeta_windup"] * 2 * math.sqrt(cp.stiffness * cp.input_inertia)
    assert m.arrays.fr_cv[r] == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("bad", [-0.01, 1.5])
def test_a_bad_zeta_windup_is_refused_by_name(bad):
    with pytest.raises(ValueError, match="zeta_windup"):
        reducers.get("planetary").build({"zeta_windup": bad})
