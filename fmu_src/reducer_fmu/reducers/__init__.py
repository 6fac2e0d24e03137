"""Reducer builders. Each module defines ``SPEC`` (a :class:`ReducerSpec`)."""
from .base import BENCH_PARAMS, ReducerSpec
from . import compact, planetary

REGISTRY = {s.name: s for s in (compact.SPEC, planetary.SPEC)}


def with_fmu():
    """The reducers that are built as FMUs."""
    return [s for s in REGISTRY.values() if s.has_fmu]


def get(name: str) -> ReducerSpec:
    """Reducer spec by CLI name ("compact") or FMU name ("CompactReducer")."""
    for s in REGISTRY.values():
        if name in (s.name, s.fmu_name):
            return s
    raise KeyError(f"unknown reducer {name!r}; available: {', '.join(REGISTRY)}")


__all__ = ["BENCH_PARAMS", "ReducerSpec", "REGISTRY", "get", "with_fmu"]
