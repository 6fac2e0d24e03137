"""What every reducer provides, and the parameters all FMUs share.

A reducer is data: a parameter table and a small builder that lays out bodies
and elements with :class:`~reducer_fmu.engine.builder.ModelBuilder` and
declares its contract on the compiled :class:`~reducer_fmu.engine.model.Model`
(ports, rigid kinematics, excitation orders, parameters). Port DOFs are named
in ``Model.ports``:

- ``input``: the input shaft (motor rotor + input gear), angle phi_in;
- ``flange``: the output flange, angle phi_out (prescribed by the load model in
  load_mode 0; carrying the inertia J_load in load_modes 1 and 2).

The contract as a whole is written down in docs/fmu-contract.md.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

from ..engine import cosim
from ..engine.builder import Scales
from ..engine.checks import ParameterError
from ..engine.codes import OUT_ANGLE, OUT_EL_SUM, OUT_ELEMENT, OUT_PEAK_SHARE, OUT_POINT_ACC, OUT_SHARE
from ..params import Param
from .contract import coupling

CONTRACT_PARAMS = (
    Param("drive_mode", 0, "", "0: input shaft driven by tau_in (co-simulation); "
          "1: input shaft follows speed w_in_ref (test-bench speed source); 2: input shaft driven by the "
          "drive's position loop toward phi_in_ref, sampled at servo_rate inside the step, with tau_in as "
          "its feedforward (co-simulation; the model is drive_mode 0's)", "FMU contract",
          lo=0, hi=2, integer=True),
    Param("load_mode", 0, "", "0: output flange follows phi_out/w_out (co-simulation, motion "
          "coupling); 1: output carries inertia J_load braked by tau_load (test bench); 2: "
          "co-simulation with the link's inertia J_load inside the FMU: each step starts at "
          "phi_out/w_out, the link moves under the reducer torque and tau_link, tau_out is the "
          "step's mean (interface coupling, docs/fmu-contract.md)", "FMU contract",
          lo=0, hi=2, integer=True),
    Param("start_loaded", 0, "", "0: start at the rigid assembly position (the load steps on at "
          "t = 0); 1: start from the static equilibrium under the inputs at the start "
          "(meshes and bearings already deflected: no load-step transient; with drive_mode 0 and "
          "load_mode 2 the flange held at phi_out, the reducer wound up under tau_in); 2: start from the "
          "bench's periodic steady state at w_in_ref and tau_load (drive_mode 1, load_mode 1: "
          "shooting over one input revolution from the static equilibrium, docs/fmu-contract.md)",
          "FMU option", lo=0, hi=2, integer=True),
    Param("J_load", 0.05, "kg.m2", "load inertia at the output flange: the bench's (load_mode 1) "
          "or the link's as the joint sees it (load_mode 2)",
          "chosen: of the order of a humanoid shank+foot about the knee (0.05 kg*m^2)",
          lo=0.0, lo_open=True),
    Param("bench_damping", 0.0, "N.m.s/rad", "damping of the test bench's load machine against its "
          "mean speed: torque -bench_damping (w_out - w_in/ratio) on the flange, e.g. a dynamometer's "
          "speed loop and the couplings' damping. It carries no load (zero under rigid motion) and damps "
          "the load inertia's torsional mode. Only the test bench has it (drive_mode 1, load_mode 1); "
          "the co-simulation layouts have no load machine",
          "chosen: 0, an ideal brake of constant torque; a calibration parameter (a bench's load train "
          "is rarely documented)", lo=0.0, hi=1e4),
    Param("stiffness_scale", 1.0, "1", "study scale on every mesh, shaft and bearing stiffness "
          "(curve breaks at the same torques; damping coefficients x sqrt(scale), so damping "
          "ratios stay)", "FMU contract: 1 = the preset", lo=0.0, hi=1e3, lo_open=True),
    Param("backlash_scale", 1.0, "1", "study scale on every backlash (mesh and shaft dead zones; "
          "bearing clearances stay)", "FMU contract: 1 = the preset", lo=0.0, hi=1e3),
    Param("te_scale", 1.0, "1", "study scale on every transmission-error harmonic amplitude",
          "FMU contract: 1 = the preset", lo=0.0, hi=1e3),
)


def torque_ratings(rated: float, rated_source: str, peak: float, peak_source: str) -> tuple:
    """The reducer's output torque ratings [N*m] as parameters (contract:
    the ``overload`` output, docs/fmu-contract.md)."""
    return (Param("rated_torque", rated, "N.m", "rated (nominal) output torque, for reference",
                  rated_source, lo=0.0, lo_open=True),
            Param("peak_torque", peak, "N.m", "peak output torque (>= rated_torque): a step after "
                  "which |tau_out| exceeds it sets overload = 1 and logs a warning: outside the "
                  "model's validity (tooth breakage, bearing damage)", peak_source, lo=0.0,
                  lo_open=True))


def check_ratings(p: dict) -> None:
    """peak_torque must not be below rated_torque."""
    if p["peak_torque"] < p["rated_torque"]:
        raise ParameterError("peak_torque", p["peak_torque"], f"[rated_torque = {p['rated_torque']:g}, inf)")


def scales(p: dict) -> Scales:
    """The builder scales from resolved contract parameters."""
    return Scales(p["stiffness_scale"], p["backlash_scale"], p["te_scale"])


def add_bench_damping(b, p: dict, input_dof: int, flange_dof: int, ratio: float) -> None:
    """The bench's load machine as a damper against its mean speed (the
    contract's bench_damping): a viscous friction on w_flange - w_input /
    ratio, whose reaction the speed source holding the input takes; only in
    the test bench (drive_mode 1, load_mode 1)."""
    if p["bench_damping"] > 0 and p["drive_mode"] == 1 and p["load_mode"] == 1:
        fr = b.friction([(flange_dof, 1.0), (input_dof, -1.0 / ratio)], viscous=p["bench_damping"],
                        name="bench")
        b.tunable("bench_damping", p["bench_damping"], "fr_cv", fr)


def windup_param(default: float, source: str) -> Param:
    """The ``zeta_windup`` parameter of a multi-element reducer (see
    :func:`compile_with_windup_damper`)."""
    return Param("zeta_windup", default, "1", "damping ratio of the reducer's windup mode (the input "
                 "side on the reducer's output stiffness against a held output), from a damper across the "
                 "reducer: torque -c (w_out - w_in/ratio) on the flange and its reaction on the input, "
                 "c = zeta_windup x 2 sqrt(k J_in) (k, J_in: the contract's output stiffness and input "
                 "inertia). Zero under rigid motion, so it carries no load; it is the damping of joints, "
                 "splines and lubricant that the element dampers, each set on its own element's "
                 "frequency, leave out of that mode", source, lo=0.0, hi=1.0)


def helix_slope_param() -> Param:
    """The ``helix_slope`` parameter of a reducer with gear meshes: each
    mesh's contact onset width (engine/laws.py onset), tunable in a native
    FMU (:func:`tune_helix_slope`)."""
    return Param("helix_slope", 0.0, "m", "helix slope deviation f_Hbeta across the face width, every mesh: "
                 "the separation grows linearly across the face, so each flank's contact spreads over this "
                 "approach (force (x + f/2)^2 / (2 f) k from first contact, the hard law's line from full "
                 "face contact). Needs backlash > 0",
                 "chosen: 0, a perfect lead (the whole face takes up load at once, the model of the source "
                 "papers' tables); ISO 1328-1 tolerates a few micrometres at grade 5", lo=0.0, hi=50e-6,
                 display="um")


def tune_helix_slope(b, p: dict, meshes) -> None:
    """Declare ``helix_slope`` the tunable onset width of every mesh element in ``meshes``."""
    for e in meshes:
        b.tunable("helix_slope", p["helix_slope"], "el_onset", e)


BEARING_DAMPING_SOURCE = ("continuous metal structures 2-4 % (Adams & Askenazi 1999): the low end, a "
                          "rolling bearing's contacts carrying little lubricant film")

WINDUP_SOURCE = ("metal structures with joints 3-7 % (Adams & Askenazi 1999); 0.05, the compact's "
                 "windup damping (Kahraman & Singh 1990's mesh damping ratio on its one compliance)")


def compile_with_windup_damper(b, p: dict, **compile_kw):
    """``b.compile(**compile_kw)`` with the windup damper of ``p["zeta_windup"]``
    (:func:`windup_param`) on w_flange - w_input / ratio (the ports and ratio
    ``compile_kw`` gives): its coefficient comes from the model compiled
    without it (the contract's :class:`~reducer_fmu.reducers.contract.Coupling`),
    so the builder compiles twice. A native FMU keeps ``zeta_windup`` tunable
    and rescales the coefficient with a study's stiffness_scale."""
    model = b.compile(**compile_kw)
    if p["zeta_windup"] == 0.0:
        return model
    cp = coupling(model)
    coef = 2.0 * math.sqrt(cp.stiffness * cp.input_inertia)
    ports = compile_kw["ports"]
    fr = b.friction([(ports["flange"], 1.0), (ports["input"], -1.0 / compile_kw["ratio"])],
                    viscous=p["zeta_windup"] * coef, viscous_from_stiffness=True, name="windup")
    b.tunable("zeta_windup", p["zeta_windup"], "fr_cv", fr, coef)
    return b.compile(**compile_kw)


def flange_free(p: dict) -> bool:
    """Whether the flange is a free body carrying J_load (load_modes 1, 2)."""
    return p["load_mode"] != 0


@dataclass(frozen=True)
class StateOutput:
    """An output value computed from the state by the C co-simulation layer
    (kinds ``codes.OUT_*``, stated in engine/csrc/reducer_cosim.h): data
    rather than code, so both FMU flavours and every host compute it the
    same way. ``resolve(model) -> (ints, reals)`` gives its parameters on a
    built model (element and DOF indices, weights)."""

    kind: int
    resolve: Callable

    def record(self, model) -> tuple:
        """(kind, ints, reals) on ``model``, as the model file carries it."""
        ints, reals = self.resolve(model)
        return self.kind, [int(i) for i in ints], [float(r) for r in reals]

    @property
    def is_rate(self) -> bool:
        """Whether the FMU reports the step mean of its rate (d rate_of / dt)."""
        return cosim.is_rate(self.kind)

    def __call__(self, model, state) -> float:
        """The instantaneous value at ``state`` (its y, u, el)."""
        _, ints, reals = self.record(model)
        return cosim.output_value(model, self.kind, ints, reals, state)

    def rate_of(self, model, state) -> float:
        """For a rate output, the quantity whose rate it reports (a point's velocity)."""
        _, ints, reals = self.record(model)
        return cosim.output_value(model, self.kind, ints, reals, state, rate=True)


def element_output(element: Callable, column: int) -> StateOutput:
    """``state.el[element(model), column]`` (columns ``codes.EL_*``)."""
    return StateOutput(OUT_ELEMENT, lambda m: ([element(m), column], []))


def element_sum(elements: Callable, column: int, weights: Callable) -> StateOutput:
    """sum_j weights(model)[j] el[elements(model)[j], column]."""
    return StateOutput(OUT_EL_SUM, lambda m: ([column, *elements(m)], weights(m)))


def share(target: Callable, group: Callable, column: int, scale: float) -> StateOutput:
    """scale el[target, column] / sum over the group (1 where the sum is 0)."""
    return StateOutput(OUT_SHARE, lambda m: ([column, target(m), *group(m)], [scale]))


def peak_share(group: Callable, column: int) -> StateOutput:
    """max |el[e, column]| / mean |el[e, column]| over the group (1 where all are 0)."""
    return StateOutput(OUT_PEAK_SHARE, lambda m: ([column, *group(m)], []))


def angle(dof: Callable, offset: Callable) -> StateOutput:
    """(q[dof(model)] + offset(model)) mod 2 pi, in [0, 2 pi) [rad]."""
    return StateOutput(OUT_ANGLE, lambda m: ([dof(m)], [offset(m)]))


def point_acceleration(body: Callable, axis: str) -> StateOutput:
    """Acceleration [m/s2] along the fixed x or y axis of the point at radius
    R on a body: ``body(model) -> (x, y, rotation, frame DOFs, R)``, its
    centre (x, y) in the frame turning with the frame DOF, the point at angle
    pi/2 + q_rotation; the FMU reports the step mean (the velocity's change
    over the step, a boxcar anti-alias filter)."""
    return StateOutput(OUT_POINT_ACC, lambda m: ([*body(m)[:4], "xy".index(axis)], [body(m)[4]]))


@dataclass(frozen=True)
class Output:
    """An extra FMU output: ``value`` a :class:`StateOutput` (computed by the
    co-simulation layer in every FMU flavour)."""

    name: str
    unit: str
    description: str
    value: StateOutput
    display: str | None = None
    integer: bool = False

    @property
    def rate_of(self) -> Callable | None:
        """For an output reported as a step-mean rate, ``rate_of(model, state)``:
        the FMU reports (rate_of(end) - rate_of(start)) / H; None otherwise."""
        return self.value.rate_of if self.value.is_rate else None


@dataclass(frozen=True)
class ReducerSpec:
    """A reducer: its parameter table, its builder and what its FMU offers.

    ``build(values) -> Model`` resolves ``values`` against ``all_params`` and
    returns a model whose contract fields (ports, ratio, kinematics,
    excitations, params) are filled. ``mode_families(model, modes)`` names
    the family of each mode (e.g. Lin & Parker's for planetaries); None when
    the reducer has no classification.
    """

    name: str                 # CLI name, e.g. "compact"
    fmu_name: str             # model identifier, e.g. "CompactReducer"
    description: str
    params: tuple             # Param table (without CONTRACT_PARAMS)
    build: Callable           # build(values: dict) -> Model
    outputs: tuple = field(default_factory=tuple)
    default_speed_rpm: float = 1000.0
    default_load_nm: float = 30.0
    bench_outputs: tuple = ()  # extra outputs the test bench records and analyses (accelerometers)
    bench_J_load: float | None = None   # the bench's load inertia [kg*m^2] (None: the contract's J_load)
    bench_J_load_source: str = ""
    # how the bench starts (the FMU's start_loaded): 1 the static equilibrium, 2 the periodic steady state
    bench_start: int = 1
    bench_start_source: str = "chosen: the static equilibrium; the start-up transient is excluded from the analysis"
    # tables among the parameters, as (name, description, member parameter names):
    # an FMI 3.0 FMU declares each as an array variable beside its scalar members
    tables: tuple = ()
    default_tol: float = 1e-6  # the FMU's default integrator tolerance
    default_tol_source: str = "chosen: deflection errors ~1e-6 of the elastic scale"
    mode_families: Callable | None = None
    # balance(values) -> dict: the reducer's counterweights (reducer-fmu counterweights)
    balance: Callable | None = None
    # the catalogue unit a preset spec was made from (reducers/catalogue.py), as
    # its file record: a preset's Python FMU rebuilds the spec from it
    preset: dict | None = None

    @property
    def all_params(self) -> tuple:
        return tuple(self.params) + CONTRACT_PARAMS
