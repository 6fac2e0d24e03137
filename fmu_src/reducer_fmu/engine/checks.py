"""Input checks with messages that name the variable and its allowed range."""
from __future__ import annotations

import math


class ParameterError(ValueError):
    """A value outside its allowed range; ``name`` is the offending variable."""

    def __init__(self, name: str, value, allowed: str):
        self.name = name
        self.value = value
        self.allowed = allowed
        super().__init__(f"{name} = {value!r} is outside the allowed range {allowed}")


def describe_range(lo, hi, lo_open=False, hi_open=False) -> str:
    left = "(" if lo_open or lo == -math.inf else "["
    right = ")" if hi_open or hi == math.inf else "]"
    return f"{left}{lo:g}, {hi:g}{right}"


def check_range(name: str, value, lo=-math.inf, hi=math.inf, lo_open=False, hi_open=False):
    """Raise :class:`ParameterError` unless ``value`` is a finite number in range."""
    allowed = describe_range(lo, hi, lo_open, hi_open)
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(name, value, allowed) from None
    if not math.isfinite(v):
        raise ParameterError(name, value, allowed)
    if v < lo or v > hi or (lo_open and v == lo) or (hi_open and v == hi):
        raise ParameterError(name, value, allowed)
    return v
