"""Native FMI 3.0 FMUs (the C core plus fmu/csrc/fmi3_reducer.c over the same
co-simulation layer and model file as the FMI 2.0 ones), over every
registered reducer: fmpy validation and modelDescription 3.0, bit-identity
with the FMI 2.0 native FMU at the bench, FMU state, and the FMI 2.0
bad-input matrix."""
import math
import subprocess
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from fmpy import extract, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from lxml import etree

from helpers import (Instance3, assert_step_refused, check_backwards_communication_point, check_bad_step_size,
                     check_no_equilibrium, check_non_finite_input, check_overload, check_tunable_out_of_range,
                     reset_and_reuse, set_rejected, BAD_STEP_SIZES, INPUT_NAMES, NON_FINITE,
                     TUNABLES_OUT_OF_RANGE)
from reducer_fmu import reducers
from reducer_fmu.fmu.native import fmi_headers, native_outputs
from reducer_fmu.units import RPM

SPECS = reducers.all_specs()


def bench_start(spec) -> dict:
    return {"drive_mode": 1, "load_mode": 1, "start_loaded": 1, "w_in_ref": spec.default_speed_rpm * RPM,
            "tau_load": math.copysign(spec.default_load_nm, spec.build({}).ratio)}


@pytest.mark.parametrize("spec", SPECS, ids=[s.name for s in SPECS])
def test_validates_with_units_time_and_structure(spec, fmi3_fmus):
    path = fmi3_fmus[spec.name]
    assert validate_fmu(str(path)) == []
    with zipfile.ZipFile(path) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
        names = set(zf.namelist())
    assert root.get("fmiVersion") == "3.0"
    assert f"binaries/x86_64-linux/{spec.fmu_name}.so" in names and "resources/model.bin" in names
    assert "sources/buildDescription.xml" in names
    cs = root.find("CoSimulation")
    assert cs.get("canHandleVariableCommunicationStepSize") == "true" and cs.get("canSerializeFMUState") == "true"
    rad = root.find("UnitDefinitions/Unit[@name='rad']")
    assert {d.get("name") for d in rad.findall("DisplayUnit")} >= {"deg", "arcmin", "arcsec"}
    te = root.find("ModelVariables/Float64[@name='te']")
    assert te.get("unit") == "rad" and te.get("displayUnit") == "arcmin" and te.get("causality") == "output"
    assert root.find("ModelVariables/Float64[@name='time']").get("causality") == "independent"
    assert root.find("ModelVariables/Int32[@name='drive_mode']").get("causality") == "parameter"
    outputs = {o.get("valueReference") for o in root.findall("ModelStructure/Output")}
    assert te.get("valueReference") in outputs


@pytest.mark.parametrize("spec", SPECS, ids=[s.name for s in SPECS])
def test_bench_equals_the_fmi2_native_fmu_bit_for_bit(spec, fmi3_fmus, native_fmus):
    """fmpy simulate at the reducer's bench (speed source, brake, from the
    static equilibrium): every output at every output point, as the FMI 2.0
    native FMU gives it."""
    names = ["tau_out", "te", "w_in", "phi_in", "tau_motor", "E_loss", *(o.name for o in native_outputs(spec))]
    kw = dict(stop_time=0.02, output_interval=1e-4, start_values=bench_start(spec), output=names, validate=True)
    r3 = simulate_fmu(str(fmi3_fmus[spec.name]), **kw)
    r2 = simulate_fmu(str(native_fmus[spec.name]), **kw)
    assert r3.size == r2.size == 201
    assert np.abs(r3["tau_out"]).max() > 0.5 * spec.default_load_nm
    for n in ["time", *names]:
        np.testing.assert_array_equal(r3[n], r2[n])


def _steps(i, n, t0, H=1e-4, names=("tau_out", "te", "w_in", "E_loss")):
    rows = []
    for k in range(n):
        i.fmu.doStep(t0 + k * H, H)
        rows.append(i.get(*names))
    return np.array(rows)


@pytest.mark.parametrize("spec", SPECS, ids=[s.name for s in SPECS])
def test_state_serialised_repeats_200_steps(spec, fmi3_fmus, tmp_path):
    """Saved after 100 steps, serialised, 200 steps; restored in this instance
    and deserialised in a fresh one, the 200 steps repeat bit for bit."""
    d = extract(str(fmi3_fmus[spec.name]), unzipdir=str(tmp_path))
    a, b = Instance3(fmi3_fmus[spec.name], d), Instance3(fmi3_fmus[spec.name], d)
    try:
        start = bench_start(spec)
        for i in (a, b):
            i.init(**start)
        _steps(a, 100, 0.0)
        saved = a.fmu.getFMUState()
        blob = a.fmu.serializeFMUState(saved)
        first = _steps(a, 200, 100e-4)
        a.fmu.setFMUState(saved)
        np.testing.assert_array_equal(_steps(a, 200, 100e-4), first)
        b.fmu.setFMUState(b.fmu.deserializeFMUState(blob))
        np.testing.assert_array_equal(_steps(b, 200, 100e-4), first)
        a.fmu.freeFMUState(saved)
        with pytest.raises(FMICallException):
            b.fmu.deserializeFMUState(blob[:100])
    finally:
        a.close()
        b.close()


@pytest.fixture(scope="module", params=SPECS, ids=[s.name for s in SPECS])
def fmi3_dir(request, fmi3_fmus, tmp_path_factory):
    spec = request.param
    return spec, fmi3_fmus[spec.name], extract(str(fmi3_fmus[spec.name]), unzipdir=str(tmp_path_factory.mktemp("f3")))


@pytest.fixture
def inst(fmi3_dir):
    """An FMI 3.0 instance of each reducer: the FMI 2.0 bad-input matrix below
    (tests/test_native.py's cases) runs on every one."""
    spec, path, d = fmi3_dir
    i = Instance3(path, d)
    i.spec = spec
    yield i
    i.close()


@pytest.mark.parametrize("name", INPUT_NAMES)
@pytest.mark.parametrize("bad", NON_FINITE)
def test_non_finite_input_is_rejected_and_named(inst, name, bad):
    check_non_finite_input(inst, name, bad)


@pytest.mark.parametrize("h", BAD_STEP_SIZES)
def test_bad_step_size_is_refused(inst, h):
    check_bad_step_size(inst, h)


def test_communication_point_going_backwards_is_refused(inst):
    check_backwards_communication_point(inst)


@pytest.mark.parametrize("name,value", TUNABLES_OUT_OF_RANGE)
def test_tunable_parameter_out_of_range_is_rejected_and_named(inst, name, value):
    check_tunable_out_of_range(inst, name, value)


def test_fixed_parameter_is_refused_with_how_to_bake_it(inst):
    (j,) = inst.get("rated_torque")
    set_rejected(inst, rated_torque=2 * j)
    assert any("rated_torque" in m and "--set rated_torque=" in m for s, m in inst.log if s == 3)


def test_parameter_change_after_initialization_is_refused(inst):
    inst.init()
    set_rejected(inst, tolerance=1e-4)
    assert any("tolerance" in m and "after initialization" in m for _, m in inst.log)
    assert_step_refused(inst, "tolerance")
    reset_and_reuse(inst)


def test_a_value_of_the_wrong_type_is_refused_by_name(inst):
    with pytest.raises(FMICallException):
        inst.fmu.setFloat64([inst.vr["drive_mode"]], [1.0])
    assert any("drive_mode is an Int32 variable" in m for _, m in inst.log)


def test_start_loaded_without_an_equilibrium_is_reported(inst):
    check_no_equilibrium(inst)


@pytest.mark.parametrize("factor", [1.5, 1e7], ids=["1.5x_peak", "far_beyond"])
def test_overload_sets_the_status_and_names_the_torque(inst, factor):
    check_overload(inst, inst.spec, factor)


HOST_DIR = Path(__file__).parent / "c_host"


@pytest.fixture(scope="module")
def host3(tmp_path_factory):
    """tests/c_host/fmi3_host.c on the Reference-FMUs' import layer
    (c_host/reference_fmus), built with gcc and AddressSanitizer."""
    out = tmp_path_factory.mktemp("host3") / "fmi3_host"
    ref = HOST_DIR / "reference_fmus"
    cmd = ["gcc", "-std=c99", "-D_POSIX_C_SOURCE=200809L", "-O1", "-g", "-fsanitize=address",
           "-I", str(ref), "-I", str(fmi_headers(3)), str(HOST_DIR / "fmi3_host.c"), str(ref / "FMI.c"),
           str(ref / "FMI3.c"), "-ldl", "-o", str(out)]
    subprocess.run(cmd, check=True, capture_output=True)
    return out


@pytest.mark.parametrize("spec", SPECS, ids=[s.name for s in SPECS])
def test_plain_c_host_instantiates_steps_and_frees_under_asan(spec, host3, fmi3_fmus, tmp_path):
    """No Python in the host's process: 20 instantiate-run-free cycles of the
    bench under AddressSanitizer through the Reference-FMUs' import layer;
    the outputs equal fmpy's run of the same FMU through the same points."""
    path = fmi3_fmus[spec.name]
    d = extract(str(path), unzipdir=str(tmp_path))
    i = Instance3(path, d)
    start = bench_start(spec)
    names = ("tau_out", "te", "w_in", "E_loss")
    try:
        i.init(**start)
        for k in range(20):
            i.fmu.doStep(k * 1e-4, 1e-4)
        ref = i.get(*names)
        vr, types, token = i.vr, i.types, i.md.guid
    finally:
        i.close()
    args = [str(host3), d, spec.fmu_name, token, "0.002", "0.0001", "--repeat", "20"]
    args += [f"{vr[k]}=i:{v}" if types[k] == "Integer" else f"{vr[k]}={v!r}" for k, v in start.items()]
    args += ["--"] + [str(vr[n]) for n in names]
    proc = subprocess.run(args, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    got = [float(line.split()[1]) for line in proc.stdout.split("\n")[:len(names)]]
    assert got == ref


def _bench_instance(path, d, early: bool, tau_load: float, w_in: float = 10.0, tolerance=None):
    from fmpy import read_model_description
    from fmpy.fmi3 import FMU3Slave
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU3Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="t")
    s.instantiate(earlyReturnAllowed=early)
    s.setInt32([vr["drive_mode"], vr["load_mode"], vr["start_loaded"]], [1, 1, 1])
    s.setFloat64([vr["w_in_ref"], vr["tau_load"]], [w_in, tau_load])
    if tolerance is not None:
        s.setFloat64([vr["tolerance"]], [tolerance])
    s.enterInitializationMode(startTime=0.0)
    s.exitInitializationMode()
    return s, vr


def test_early_return_at_the_backlash_impact_and_continuing_repeats_the_run(fmi3_fmus, tmp_path):
    """The compact reducer's bench (10 rad/s at the input) settled on one flank
    under a 5 N m brake, then the brake reversed: a doStep of 10 ms with
    earlyReturnAllowed returns where the mesh leaves its flank and again at the
    impact on the other one, where the mesh deflection is minus half the
    backlash (the dead zone's edge) within the event location's tolerance;
    continuing from each early return to the end of the step gives the
    uninterrupted run's outputs bit for bit."""
    path = fmi3_fmus["compact"]
    d = extract(str(path), unzipdir=str(tmp_path))
    half_gap = 0.5 * reducers.get("compact").build({}).params["backlash"]
    a, vr = _bench_instance(path, d, True, 5.0)
    b, _ = _bench_instance(path, d, False, 5.0)
    names = ["mesh_deflection", "tau_out", "te", "phi_in", "w_load", "E_loss"]
    try:
        for k in range(20):                       # settled on the + flank (no contact change)
            for s in (a, b):
                assert s.doStep(k * 1e-3, 1e-3)[2] is False
        for s in (a, b):
            s.setFloat64([vr["tau_load"]], [-5.0])
        t, T = 0.02, 0.03
        assert b.doStep(t, T - t) == (False, False, False, T)
        events = []
        while t < T:
            _, _, early, last = a.doStep(t, T - t)
            assert t < last <= T
            if early:
                events.append((last, a.getInt32([vr["contact"]])[0], a.getFloat64([vr["mesh_deflection"]])[0]))
            t = last
        assert [c for _, c, _ in events] == [0, -1]       # off the + flank, then onto the - flank
        impact = events[1][2]
        assert abs(impact + half_gap) <= 1e-9 * half_gap
        assert a.getFloat64([vr[n] for n in names]) == b.getFloat64([vr[n] for n in names])
    finally:
        a.freeInstance()
        b.freeInstance()


def test_a_deflection_crossing_zero_without_a_gap_is_no_early_return(fmi3_fmus, tmp_path):
    """The compact reducer without backlash (backlash_scale 0: its mesh a
    spring without a gap) under the same brake reversal: the mesh deflection
    changes sign, but nothing can leave contact, so doStep never returns
    early; with the backlash the same run returns twice (the test above)."""
    from fmpy import read_model_description
    from fmpy.fmi3 import FMU3Slave
    path = fmi3_fmus["compact"]
    d = extract(str(path), unzipdir=str(tmp_path))
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU3Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="t")
    s.instantiate(earlyReturnAllowed=True)
    try:
        s.setInt32([vr["drive_mode"], vr["load_mode"], vr["start_loaded"]], [1, 1, 1])
        s.setFloat64([vr["w_in_ref"], vr["tau_load"], vr["backlash_scale"]], [10.0, 5.0, 0.0])
        s.enterInitializationMode(startTime=0.0)
        s.exitInitializationMode()
        d0 = s.getFloat64([vr["mesh_deflection"]])[0]
        s.setFloat64([vr["tau_load"]], [-5.0])
        t, early = 0.0, 0
        while t < 0.01:
            _, _, e, t = s.doStep(t, 0.01 - t)
            early += e
        assert d0 > 0.0 > s.getFloat64([vr["mesh_deflection"]])[0]
        assert early == 0
    finally:
        s.freeInstance()


@pytest.mark.parametrize("spec", SPECS, ids=[s.name for s in SPECS])
def test_every_reducer_returns_early_at_contacts_and_continues_exactly(spec, fmi3_fmus, tmp_path):
    """Every reducer's bench settled under its load, then the load reversed:
    with earlyReturnAllowed the 10 ms doStep returns at contacts changing
    side (the explicit, Rosenbrock and Radau integrators alike), and
    continuing to the step's end gives the uninterrupted run's outputs bit
    for bit: a call that continues the last one takes the uninterrupted
    run's steps. modelDescription declares mightReturnEarlyFromDoStep."""
    path = fmi3_fmus[spec.name]
    with zipfile.ZipFile(path) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
    assert root.find("CoSimulation").get("mightReturnEarlyFromDoStep") == "true"
    d = extract(str(path), unzipdir=str(tmp_path))
    load = bench_start(spec)["tau_load"]
    a, vr = _bench_instance(path, d, True, load)
    b, _ = _bench_instance(path, d, False, load)
    names = ["tau_out", "te", "phi_in", "w_load", "E_loss"]
    try:
        for k in range(20):                   # the same calls while no contact changes side
            b.doStep(k * 1e-3, 1e-3)
            t = a.doStep(k * 1e-3, 1e-3)[3]
            while t < (k + 1) * 1e-3:
                t = a.doStep(t, (k + 1) * 1e-3 - t)[3]
        for s in (a, b):
            s.setFloat64([vr["tau_load"]], [-load])
        t, T = 0.02, 0.03
        b.doStep(t, T - t)
        early = 0
        while t < T:
            _, _, e, t = a.doStep(t, T - t)
            early += e
        assert early >= 1
        got, ref = (np.array(s.getFloat64([vr[n] for n in names])) for s in (a, b))
        assert list(got) == list(ref)
    finally:
        a.freeInstance()
        b.freeInstance()


def test_terminals_are_the_two_rotational_flanges(fmi3_fmus):
    """terminalsAndIcons.xml validates against FMI 3.0's schema and names the
    input and output flanges with members that are variables of the FMU, of
    the causality their kind says (inflow: an input, outflow: an output)."""
    import fmpy
    schema = etree.XMLSchema(file=str(Path(fmpy.__file__).parent / "schema" / "fmi3" / "fmi3TerminalsAndIcons.xsd"))
    with zipfile.ZipFile(fmi3_fmus["compact"]) as zf:
        doc = etree.fromstring(zf.read("terminalsAndIcons/terminalsAndIcons.xml"))
        md = ET.fromstring(zf.read("modelDescription.xml"))
    assert schema.validate(doc), schema.error_log
    causality = {v.get("name"): v.get("causality") for v in md.find("ModelVariables")}
    terms = {t.get("name"): t for t in doc.iter("Terminal")}
    assert set(terms) == {"input_flange", "output_flange"}
    for t in terms.values():
        assert t.get("terminalKind").startswith("org.modelica.Mechanics.Rotational.Interfaces.Flange_")
        for m in t.iter("TerminalMemberVariable"):
            kind, c = m.get("variableKind"), causality[m.get("variableName")]
            assert {"inflow": "input", "outflow": "output"}.get(kind, c) == c


def test_tables_are_array_variables(fmi3_fmus, tmp_path):
    """The compact's tables (torsion-curve slopes and breaks, TE harmonics) are
    constant Float64 arrays beside their scalar members: the modelDescription
    gives their length and values, fmi3GetFloat64 reads each whole (with
    scalars in one call), and setting one is refused by value reference."""
    from fmpy import read_model_description
    from fmpy.fmi3 import FMU3Slave
    path = fmi3_fmus["compact"]
    md = read_model_description(str(path))
    var = {v.name: v for v in md.modelVariables}
    spec = reducers.get("compact")
    params = spec.build({}).params
    s = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(path), unzipdir=str(tmp_path)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="t")
    s.instantiate()
    try:
        for name, _, members in spec.tables:
            v = var[name]
            assert v.variability == "constant" and [int(d.start) for d in v.dimensions] == [len(members)]
            want = [params[m] for m in members]
            assert [float(x) for x in v.start.split()] == want
            assert s.getFloat64([v.valueReference], nValues=len(members)) == want
        both = s.getFloat64([var["stiffness_breaks"].valueReference, var["T1"].valueReference], nValues=3)
        assert both == [params["T1"], params["T2"], params["T1"]]
        with pytest.raises(FMICallException):
            s.setFloat64([var["stiffness_slopes"].valueReference], [1.0, 2.0, 3.0])
        with pytest.raises(FMICallException):                  # a length that does not fit
            s.getFloat64([var["stiffness_slopes"].valueReference], nValues=2)
    finally:
        s.freeInstance()
