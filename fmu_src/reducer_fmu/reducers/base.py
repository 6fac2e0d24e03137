"""What every reducer provides, and the bench/port parameters all FMUs share.

A reducer is data: a parameter table and a small builder that lays out bodies
and elements with :class:`~reducer_fmu.engine.builder.ModelBuilder`. Port
DOFs are named in ``Model.ports``:

- ``input``: the input shaft (motor rotor + input gear), angle phi_in;
- ``flange``: the output flange, angle phi_out (prescribed by the load model in
  load_mode 0, an internal brake inertia in load_mode 1).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from ..params import Param

BENCH_PARAMS = (
    Param("drive_mode", 0, "", "0: input shaft driven by tau_in (co-simulation); "
          "1: input shaft follows speed w_in_ref (test-bench speed source)", "FMU contract",
          lo=0, hi=1, integer=True),
    Param("load_mode", 0, "", "0: output flange follows phi_out/w_out (co-simulation); "
          "1: output carries inertia J_load braked by tau_load (test bench)", "FMU contract",
          lo=0, hi=1, integer=True),
    Param("start_loaded", 0, "", "0: start at the rigid assembly position (the load steps on at "
          "t = 0); 1: start from the static equilibrium under the inputs at the start "
          "(meshes and bearings already deflected: no load-step transient)", "FMU option",
          lo=0, hi=1, integer=True),
    Param("J_load", 0.05, "kg.m2", "bench load inertia at the output flange (load_mode 1)",
          "chosen: of the order of a humanoid shank+foot about the knee (0.05 kg*m^2)",
          lo=0.0, lo_open=True),
)


@dataclass(frozen=True)
class Output:
    """An extra FMU output: ``value(model, state) -> float``; ``state.Q`` and
    ``state.el`` hold the forces and element quantities of the state
    (columns ``reducer_fmu.engine.kernel.EL_*``)."""

    name: str
    unit: str
    description: str
    value: Callable
    display: str | None = None
    integer: bool = False
    # the FMU reports d(rate_of)/dt averaged over each communication step,
    # (rate_of(end) - rate_of(start)) / H, instead of ``value`` (anti-aliased)
    rate_of: Callable | None = None


@dataclass(frozen=True)
class ReducerSpec:
    name: str                 # CLI name, e.g. "compact"
    fmu_name: str             # model identifier, e.g. "CompactReducer"
    description: str
    params: tuple             # Param table (without BENCH_PARAMS)
    build: Callable           # build(values: dict) -> Model
    outputs: tuple = field(default_factory=tuple)
    default_speed_rpm: float = 1000.0
    default_load_nm: float = 30.0
    has_fmu: bool = True      # False: model only (Python API, info, modes), not built as an FMU
    bench_outputs: tuple = ()  # extra outputs the test bench records and analyses (accelerometers)
    default_tol: float = 1e-6  # the FMU's default integrator tolerance
    default_tol_source: str = "chosen: deflection errors ~1e-6 of the elastic scale"

    @property
    def all_params(self) -> tuple:
        return tuple(self.params) + BENCH_PARAMS
