"""Parameter declarations shared by the Python API, the FMU and the CLI.

Every physical value of a preset is a :class:`Param`: SI value, unit, display
unit, allowed range, description and where the number comes from. The FMU
registers one FMI parameter per entry and declares its unit, display unit and
min/max in modelDescription.xml from this table.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .engine.checks import ParameterError, check_range, describe_range

INF = math.inf

# display units: name -> (SI unit, factor) with display = factor * SI
DISPLAY_UNITS = {
    "deg": ("rad", 180.0 / math.pi),
    "arcmin": ("rad", 60.0 * 180.0 / math.pi),
    "arcsec": ("rad", 3600.0 * 180.0 / math.pi),
    "rpm": ("rad/s", 60.0 / (2.0 * math.pi)),
    "%": ("1", 100.0),
    "kg.mm2": ("kg.m2", 1e6),
    "N.m/arcmin": ("N.m/rad", math.pi / (60.0 * 180.0)),
    "N/(mm.um)": ("N/m2", 1e-9),
    "mm": ("m", 1e3),
    "um": ("m", 1e6),
}


@dataclass(frozen=True)
class Param:
    name: str
    default: float
    unit: str
    description: str
    source: str
    lo: float = -INF
    hi: float = INF
    lo_open: bool = False
    hi_open: bool = False
    display: str | None = None
    integer: bool = False

    @property
    def allowed(self) -> str:
        if self.integer:
            if self.hi - self.lo > 8:
                return f"whole numbers in [{int(self.lo)}, {int(self.hi)}]"
            return "{" + ", ".join(str(v) for v in range(int(self.lo), int(self.hi) + 1)) + "}"
        return describe_range(self.lo, self.hi, self.lo_open, self.hi_open)

    def check(self, value):
        if self.integer:
            if isinstance(value, float) and not value.is_integer():
                raise ParameterError(self.name, value, self.allowed)
            try:
                v = int(value)
            except (TypeError, ValueError):
                raise ParameterError(self.name, value, self.allowed) from None
            if not self.lo <= v <= self.hi:
                raise ParameterError(self.name, value, self.allowed)
            return v
        return check_range(self.name, value, self.lo, self.hi, self.lo_open, self.hi_open)


def resolve(table, overrides: dict | None = None) -> dict:
    """Defaults of ``table`` with ``overrides`` applied, every value checked.
    Unknown names are an error (nothing is silently ignored)."""
    by_name = {p.name: p for p in table}
    values = {p.name: p.default for p in table}
    for k, v in (overrides or {}).items():
        if k not in by_name:
            raise KeyError(f"unknown parameter {k!r}; known: {', '.join(sorted(by_name))}")
        values[k] = v
    return {k: by_name[k].check(v) for k, v in values.items()}


def parse_assignments(pairs, option: str = "--set") -> dict:
    """``NAME=VALUE`` strings (a command line's ``option``) as {name: float}."""
    out = {}
    for item in pairs or ():
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise ValueError(f"{option} {item!r}: expected NAME=VALUE")
        try:
            out[name] = float(value)
        except ValueError:
            raise ValueError(f"{option} {item!r}: {value!r} is not a number") from None
    return out
