"""Two-stage planetary of paper B built from two stages (model level; the FMU
is not built yet, see the issue)."""
import math

import numpy as np
import pytest

from reducer_fmu import State, probe, simulate
from reducer_fmu.engine.checks import ParameterError
from reducer_fmu.reducers import planetary


def test_ratio_is_25_from_the_tooth_counts_and_rigid_motion_deflects_nothing():
    m = planetary.build({})
    assert m.ratio == 25.0 and m.n_dof == 36
    kin = np.array(m.meta["kinematics"])
    assert kin[m.ports["input"]] == pytest.approx(25.0) and kin[m.ports["flange"]] == 1.0
    d1, d2 = m.meta["stages"]
    meshes = d1.meshes_sp + d1.meshes_rp + d2.meshes_sp + d2.meshes_rp
    # rigid motion at 4 rad/s output: no mesh force (TE off: its rate would be the only term)
    m0 = planetary.build({"te_amp": 0.0})
    p0 = probe(m0, State.initial(m0, v0=kin * 4.0))
    np.testing.assert_allclose(p0.force[meshes], 0.0, atol=1e-9)


def test_inconsistent_ratio_is_refused():
    with pytest.raises(ParameterError, match="ratio"):
        planetary.build({"ratio": 20.0})


def test_lever_rule_through_both_stages():
    """Output held, torque on the input sun, no TE, no ripple: the held output
    carries 25 x the input torque (both stages lossless)."""
    m = planetary.build({"te_amp": 0.0, "n_harmonics": 0, "zeta_bearing": 0.3, "zeta_mesh": 0.3,
                         "backlash": 0.0})
    tau = 1.0
    st = State.initial(m)
    st.u[m.ports["input"]] = tau
    res = simulate(m, 0.03, 1e-3, state=st)
    assert res.reaction[-1, m.ports["flange"]] == pytest.approx(-25.0 * tau, rel=1e-4)


def test_two_stage_modes_fall_into_lin_parker_families():
    """Flange held: per stage 6 rotational modes (5 for the stage whose carrier
    is held) and 6 degenerate translational pairs, no planet modes with 3
    planets, nothing mixed -- the single-stage structure survives the
    torsional coupling of the stages."""
    from reducer_fmu.engine.modes import classify_planetary, modes
    m = planetary.build({})
    md = modes(m)
    kinds = classify_planetary(m, md, m.meta["stages"])
    assert kinds.count("mixed") == 0 and kinds.count("planet") == 0
    assert kinds.count("rotational") == 11 and kinds.count("translational") == 24
    f = md.frequencies_hz
    for k, kind in enumerate(kinds):
        mult = int(np.sum(np.abs(f - f[k]) <= 1e-7 * f[k]))
        assert mult == (2 if kind == "translational" else 1), (k, kind, f[k])


def test_cli_modes_and_info_for_the_planetary():
    from reducer_fmu.cli import info, modes_table
    t = modes_table("planetary")
    assert len(t["modes"]) == 35 and {r["family"] for r in t["modes"]} == {"rotational", "translational"}
    d = info("planetary")
    assert d["ratio"] == 25.0
    assert d["excitation_Hz_per_1000rpm_input"]["stage-1 mesh"] == pytest.approx(240.0)
    assert d["excitation_Hz_per_1000rpm_input"]["stage-2 mesh"] == pytest.approx(56.0)
