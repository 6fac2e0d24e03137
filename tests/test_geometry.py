"""Gear geometry (groundwork for the planetary reducer)."""
import math

import numpy as np
import pytest

from reducer_fmu.reducers.gear_geometry import GearPair, planetary_mesh_frequency, planetary_ratio

DEG = math.pi / 180


def _rack_contact_ratio(z, alpha):
    """Pinion against a rack (addendum m): the rack's share of the path of
    contact is m/sin(alpha) along the line of action."""
    r, rb = z / 2, z / 2 * math.cos(alpha)
    return (math.sqrt((r + 1) ** 2 - rb ** 2) - r * math.sin(alpha) + 1 / math.sin(alpha)) / (
        math.pi * math.cos(alpha))


def test_spur_contact_ratio_table_value():
    # 20/20 teeth, 20 deg, full depth: 1.557 in the standard tables
    assert GearPair(20, 20, 1e-3, 20 * DEG).transverse_contact_ratio == pytest.approx(1.557, abs=1e-3)


@pytest.mark.parametrize("internal", [False, True])
def test_contact_ratio_tends_to_the_rack_value(internal):
    """External and internal mates both approach the rack as z2 grows."""
    eps = GearPair(18, 9000, 1e-3, 20 * DEG, internal=internal)
    assert eps.transverse_contact_ratio == pytest.approx(_rack_contact_ratio(18, 20 * DEG), rel=2e-3)


def test_internal_mesh_has_more_contact_than_external():
    ext = GearPair(18, 27, 0.8e-3, 20 * DEG, 20 * DEG)
    ring = GearPair(27, 72, 0.8e-3, 20 * DEG, 20 * DEG, internal=True)
    assert ring.transverse_contact_ratio > ext.transverse_contact_ratio > 1.0


def test_helical_geometry_and_overlap():
    p = GearPair(18, 27, 0.8e-3, 20 * DEG, 20 * DEG, b=10e-3)
    assert p.alpha_t == pytest.approx(math.atan(math.tan(20 * DEG) / math.cos(20 * DEG)))
    # paper B Table 1 prints the sun "base" diameter 15.32 mm = z m_n / cos(beta), the pitch diameter
    assert 2 * p.pitch_radius(18) == pytest.approx(15.32e-3, abs=0.01e-3)
    assert p.overlap_ratio == pytest.approx(10e-3 * math.sin(20 * DEG) / (math.pi * 0.8e-3))
    assert p.total_contact_ratio == pytest.approx(p.transverse_contact_ratio + p.overlap_ratio)


def test_paper_b_planetary_ratio_is_25_and_mesh_frequency_is_kinematic():
    assert planetary_ratio(18, 72) * planetary_ratio(21, 84) == 25.0
    n_s = 1000.0
    f = planetary_mesh_frequency(n_s, 18, 72)
    n_c = n_s / 5.0
    assert f == pytest.approx(n_c * 72 / 60)      # teeth of the fixed ring passing per second
    assert f == pytest.approx(240.0)


def test_bad_geometry_is_refused():
    with pytest.raises(ValueError, match="z2 > z1"):
        GearPair(30, 20, 1e-3, 20 * DEG, internal=True)
    with pytest.raises(ValueError, match="alpha_n"):
        GearPair(20, 30, 1e-3, 60 * DEG)


def test_contact_line_stiffness_spur_limit_whole_overlap_and_mean():
    """The contact-line length over the mesh cycle: without overlap it is the
    rectangular single/double-contact wave (builder.rectangular_mesh_stiffness,
    an independent closed form); with a whole-number overlap ratio the total
    length is constant (a classic property of helical gears: as one line
    leaves the zone another enters); its mean is eps_alpha lines of full
    width at any overlap; a fractional overlap leaves a ripple far below the
    spur one."""
    import numpy as np
    from reducer_fmu.engine.builder import rectangular_mesh_stiffness
    from reducer_fmu.reducers.gear_geometry import contact_line_length, contact_line_ripple
    _, rect = rectangular_mesh_stiffness(1.6, 1.0, 2.0, 6)
    spur = contact_line_ripple(1.6, 0.0, 6)
    assert [o for o, _, _ in spur] == [o for o, _, _ in rect]
    for (_, a, ph), (_, ar, phr) in zip(spur, rect):
        assert a == pytest.approx(ar, rel=1e-3, abs=1e-4)       # 8192 samples of a step
        if ar > 1e-3:
            assert math.cos(ph) == pytest.approx(math.cos(phr), abs=1e-6)
    u = np.linspace(0.0, 1.0, 2000, endpoint=False)
    for eb in (1.0, 2.0):
        assert np.ptp(contact_line_length(u, 1.46, eb)) < 1e-12
        assert contact_line_ripple(1.46, eb, 6) == []
    for eb in (0.0, 0.3, 1.09, 1.63):
        assert contact_line_length(u, 1.46, eb).mean() == pytest.approx(1.0, abs=1e-3)
    assert max(a for _, a, _ in contact_line_ripple(1.46, 1.09, 6)) < 0.2 * max(
        a for _, a, _ in contact_line_ripple(1.46, 0.0, 6))
