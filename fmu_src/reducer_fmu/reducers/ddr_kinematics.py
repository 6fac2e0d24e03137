"""Kinematics of the Double Differential Reducer (DDR): Willis' equation per
bevel differential, the compatibility of a tooth set, and a ratio search.

Layout (all side gears on the main axis z, both planet bodies on the carrier):

- outer differential: input gear 1 and the housing-fixed gear 4 on either side
  of the planets 2 and 3;
- inner differential: gears 6 and 7, rigidly joined to 2 and 3 (planet bodies
  26 and 37), between gear 5 and the output gear 8;
- gear 5 turns with the input shaft (our reading of the source's structure:
  it "supports and splits the power flow").

Willis' equation, for side gears a and b on either side of one planet gear
(equal module at the mesh, so pitch radii go as tooth numbers):
``z_a (w_a - w_c) = -z_b (w_b - w_c)``. With w_4 = 0 the outer set gives
``w_c = w_1 z_1 / (z_1 + z_4)``. Planet body 26 is driven both by gear 1
(through z_2) and by gear 5 (through z_6) at the input speed, which is one
motion only when ``z_5 z_2 = z_6 z_1``: otherwise the train locks. The inner
set then gives ``w_8 = w_c - (z_5 / z_8)(w_1 - w_c)``, so

    i = w_1 / w_8 = ((z_1 + z_4) / z_1) / (1 - z_6 z_4 / (z_8 z_2)).

Planet spin relative to the carrier (positive as gear 1's relative motion
drives it): ``w_p = (z_1 / z_2)(w_1 - w_c)``.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

Z_MIN, Z_MAX = 5, 400       # tooth numbers accepted at all (the search has its own bounds)
ETA_MESH = 0.99             # chosen: per-mesh efficiency of a ground spiral-bevel mesh, for the estimate


class IncompatibleTeeth(ValueError):
    """A tooth set that does not give a one-degree-of-freedom train;
    ``param`` names the tooth number the failing relation is reported on."""

    def __init__(self, param: str, message: str):
        super().__init__(message)
        self.param = param


@dataclass(frozen=True)
class ToothSet:
    """Tooth numbers of the eight bevel gears; 3 = 2 and 7 = 6 (two identical power paths)."""

    z1: int
    z2: int
    z4: int
    z5: int
    z6: int
    z8: int

    @property
    def z3(self) -> int:
        return self.z2

    @property
    def z7(self) -> int:
        return self.z6

    def check(self) -> "ToothSet":
        """Raise :class:`IncompatibleTeeth` naming the relation that fails."""
        for name, z in asdict(self).items():
            if int(z) != z or not Z_MIN <= z <= Z_MAX:
                raise IncompatibleTeeth(name, f"{name} = {z!r}: tooth numbers must be whole numbers in "
                                        f"[{Z_MIN}, {Z_MAX}]")
        if self.z5 * self.z2 != self.z6 * self.z1:
            raise IncompatibleTeeth(
                "z5", f"z5*z2 = {self.z5}*{self.z2} = {self.z5 * self.z2} differs from z6*z1 = "
                f"{self.z6}*{self.z1} = {self.z6 * self.z1}: gears 1 and 5 both turn with the input and "
                "would drive planet body 26 at different speeds (the train locks)")
        if self.z6 * self.z4 == self.z8 * self.z2:
            raise IncompatibleTeeth(
                "z8", f"z6*z4 = z8*z2 = {self.z6 * self.z4}: the output gear 8 would stand still "
                "(infinite ratio)")
        return self

    # ---- speeds per unit input speed --------------------------------------------
    @property
    def carrier(self) -> float:
        """w_c / w_1."""
        return self.z1 / (self.z1 + self.z4)

    @property
    def planet(self) -> float:
        """Planet spin relative to the carrier, w_p / w_1."""
        return self.z1 / self.z2 * (1.0 - self.carrier)

    @property
    def output(self) -> float:
        """w_8 / w_1."""
        return self.carrier - self.z5 / self.z8 * (1.0 - self.carrier)

    @property
    def ratio(self) -> float:
        """Signed ratio i = w_1 / w_8."""
        return 1.0 / self.output

    def mesh_orders(self) -> dict:
        """Mesh cycles per input revolution of each mesh pair (teeth passing in
        the carrier frame): 12/13 and 56/57 at the input gears, 24/34 at the
        housing gear, 68/78 at the output gear."""
        c = self.carrier
        return {"12": self.z1 * abs(1.0 - c), "24": self.z4 * abs(c),
                "56": self.z5 * abs(1.0 - c), "68": self.z8 * abs(self.output - c)}

    def mesh_power(self) -> dict:
        """Power each side gear passes through its meshes in the carrier frame,
        per input power (rigid, lossless): input side |1 - w_c/w_1|, housing
        gear |i - 1| |w_c/w_1|, output gear |w_8 - w_c| / |w_8|. Their sum is
        the power the meshes carry; far above 1 when the ratio comes from a
        small difference (power circulates)."""
        c, o, i = self.carrier, self.output, self.ratio
        return {"input (12, 56)": abs(1.0 - c), "housing (24)": abs(i - 1.0) * abs(c),
                "output (68)": abs(o - c) / abs(o)}

    def efficiency(self, eta_mesh: float = ETA_MESH) -> float:
        """First-order efficiency estimate 1 - (1 - eta_mesh) * sum(mesh power)
        (losses of each mesh on the power it carries in the carrier frame)."""
        return 1.0 - (1.0 - eta_mesh) * sum(self.mesh_power().values())

    def pitch_speed(self, m_mean: float, beta: float) -> float:
        """Largest pitch-line speed of any mesh in the carrier frame per unit input
        speed [m/s per rad/s], for mean normal module ``m_mean`` [m] and spiral
        angle ``beta`` [rad]: what sliding and heating scale with."""
        c, o = self.carrier, self.output
        r = m_mean / (2.0 * math.cos(beta))
        return r * max(self.z1 * abs(1 - c), self.z4 * abs(c), self.z5 * abs(1 - c), self.z8 * abs(o - c))

    def hunting(self) -> bool:
        """Every meshing pair has coprime tooth numbers (each tooth meets every
        tooth of its mate: wear and errors spread)."""
        pairs = ((self.z1, self.z2), (self.z2, self.z4), (self.z5, self.z6), (self.z6, self.z8))
        return all(math.gcd(a, b) == 1 for a, b in pairs)

    def describe(self, m_mean: float, beta: float) -> dict:
        """Every figure of the set; the pitch speed for mean normal module
        ``m_mean`` [m] and spiral angle ``beta`` [rad]."""
        return dict(teeth=dict(z1=self.z1, z2=self.z2, z3=self.z3, z4=self.z4, z5=self.z5,
                               z6=self.z6, z7=self.z7, z8=self.z8),
                    ratio=self.ratio, carrier_per_input=self.carrier,
                    mesh_orders=self.mesh_orders(), mesh_power=self.mesh_power(),
                    efficiency_estimate=self.efficiency(),
                    pitch_speed_per_1000rpm=self.pitch_speed(m_mean, beta) * 1000 * 2 * math.pi / 60,
                    hunting=self.hunting())


def search(target: float, *, min_teeth: int = 12, max_teeth: int = 70, tolerance: float = 1e-3,
           limit: int = 20, eta_mesh: float = ETA_MESH) -> list:
    """Compatible tooth sets with |i / target - 1| <= ``tolerance``, best first:
    sorted by ratio error; sets with the same ratio (to 1e-12) hunting tooth
    sets first, then by estimated efficiency and smallest largest gear. Returns
    [(ratio_error, ToothSet)] of at most ``limit`` sets."""
    if not (math.isfinite(target) and abs(target) > 1.0):
        raise ValueError(f"target = {target!r}: the ratio must satisfy |target| > 1")
    if not (Z_MIN <= min_teeth <= max_teeth <= Z_MAX):
        raise ValueError(f"min_teeth = {min_teeth}, max_teeth = {max_teeth}: need "
                         f"{Z_MIN} <= min_teeth <= max_teeth <= {Z_MAX}")
    if not 0 < tolerance < 1:
        raise ValueError(f"tolerance = {tolerance!r}: allowed (0, 1)")
    z = np.arange(min_teeth, max_teeth + 1)
    z2, z6 = np.meshgrid(z, z, indexing="ij")
    found = []
    for z1 in z:
        whole = (z6 * z1) % z2 == 0                  # z5 = z6 z1 / z2 must be whole
        z5 = z6 * z1 // z2
        ok = whole & (z5 >= min_teeth) & (z5 <= max_teeth)
        a2, a5, a6 = z2[ok], z5[ok], z6[ok]
        for z4 in z:
            outer = (z1 + z4) / z1
            need = 1.0 - outer / target              # required z6 z4 / (z8 z2)
            if need <= 0.0:
                continue
            x = a6 * z4 / (a2 * need)
            for z8 in (np.floor(x).astype(int), np.ceil(x).astype(int)):
                den = 1.0 - a6 * z4 / (np.maximum(z8, 1) * a2)
                good = (z8 >= min_teeth) & (z8 <= max_teeth) & (a6 * z4 != z8 * a2)
                with np.errstate(divide="ignore"):
                    err = np.abs(outer / den / target - 1.0)
                for k in np.flatnonzero(good & (err <= tolerance)):
                    found.append((float(err[k]), ToothSet(int(z1), int(a2[k]), int(z4), int(a5[k]),
                                                          int(a6[k]), int(z8[k]))))
    uniq = {ts: err for err, ts in found}
    ranked = sorted(((e, t) for t, e in uniq.items()),
                    key=lambda et: (round(et[0], 12), not et[1].hunting(), -et[1].efficiency(eta_mesh),
                                    max(asdict(et[1]).values())))
    return ranked[:limit]
