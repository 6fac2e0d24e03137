"""Native FMUs (the C core plus fmu/csrc/fmi2_reducer.c, no Python in the
importer's process), over every registered reducer: fmpy
validation and modelDescription, bit-identity with the pythonfmu FMU, a
plain C host built here, FMU state, independent instances, the bad-input
matrix and a 10^6-step run."""
import math
import shutil
import subprocess
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from fmpy import extract
from fmpy.fmi1 import FMICallException

from helpers import (Instance, assert_step_refused, check_backwards_communication_point,
                     check_bad_step_size, check_no_equilibrium, check_non_finite_input, check_overload,
                     check_tunable_out_of_range, reset_and_reuse, set_rejected, BAD_STEP_SIZES, INPUT_NAMES,
                     NON_FINITE, TUNABLES_OUT_OF_RANGE)
from reducer_fmu import reducers
from reducer_fmu.fmu.build import validate
from reducer_fmu.fmu.native import build_native, fmi_headers, native_outputs
from reducer_fmu.units import RPM

NATIVE = reducers.all_specs()
BENCH_OUT = ("tau_out", "te", "w_in", "w_load", "tau_motor", "phi_load", "P_in", "P_out", "E_loss")


@pytest.fixture(scope="module", params=NATIVE, ids=[s.name for s in NATIVE])
def both(request, native_fmus, reducer_fmus, tmp_path_factory):
    """(spec, native path, its folder, Python FMU path, its folder)."""
    spec = request.param
    nat, py = native_fmus[spec.name], reducer_fmus[spec.name]
    return (spec, nat, extract(str(nat), unzipdir=str(tmp_path_factory.mktemp("nat"))), py,
            extract(str(py), unzipdir=str(tmp_path_factory.mktemp("py"))))


@pytest.fixture
def inst(both):
    spec, nat, nat_dir, _, _ = both
    i = Instance(nat, nat_dir)
    i.spec = spec
    yield i
    i.close()


def bench_inputs(spec):
    w = spec.default_speed_rpm * RPM
    return {"w_in_ref": w, "tau_load": math.copysign(spec.default_load_nm, spec.build({}).ratio)}


def run(i, n, H, inputs=None, t0=0.0, names=BENCH_OUT):
    """n doSteps at communication points t0 + k H; the outputs after each."""
    rows = []
    for k in range(n):
        if inputs:
            i.set(**inputs(t0 + k * H))
        i.s.doStep(currentCommunicationPoint=t0 + k * H, communicationStepSize=H)
        rows.append(i.get(*names))
    return np.array(rows)


def test_validate_and_model_description(both):
    spec, nat, nat_dir, _, _ = both
    assert validate(nat) == []
    root = ET.parse(f"{nat_dir}/modelDescription.xml").getroot()
    cs = root.find("CoSimulation")
    assert cs.get("needsExecutionTool") == "false"
    assert cs.get("canHandleVariableCommunicationStepSize") == "true"
    assert cs.get("canGetAndSetFMUstate") == cs.get("canSerializeFMUstate") == "true"
    assert root.find("DefaultExperiment") is not None
    listed = [f.get("name") for f in cs.find("SourceFiles")]
    assert "fmi2_reducer.c" in listed and "reducer_core.c" in listed
    for name in listed:
        assert (Path(nat_dir) / "sources" / name).is_file()
    assert (Path(nat_dir) / "binaries" / "linux64" / f"{spec.fmu_name}.so").is_file()
    units = {u.get("name") for u in root.find("UnitDefinitions")}
    for sv in root.find("ModelVariables"):
        assert sv.get("description"), sv.get("name")
        real = sv.find("Real")
        if real is not None:
            assert real.get("unit") in units, sv.get("name")
    te = next(sv for sv in root.find("ModelVariables") if sv.get("name") == "te")
    assert te.find("Real").get("displayUnit") == "arcmin"


def _pair(both, inputs=None, **params):
    spec, nat, nat_dir, py, py_dir = both
    a, b = Instance(py, py_dir), Instance(nat, nat_dir)
    for i in (a, b):
        i.init(inputs, **params)
    return a, b


@pytest.mark.parametrize("mode", ["bench", "bench_loaded", "cosim_link", "cosim_motion"])
def test_native_equals_the_python_fmu_bit_for_bit(both, mode):
    """The same outputs as the pythonfmu FMU at every communication point:
    the bench (speed source, brake), the bench from the static equilibrium
    under its load (start_loaded = 1, the C core's), the link inertia inside the FMU
    (load_mode 2: rigid moves onto the link, mean link torque) and the
    flange following a prescribed motion (load_mode 0)."""
    spec = both[0]
    ratio = spec.build({}).ratio
    w_out = spec.default_speed_rpm * RPM / ratio
    tau = spec.default_load_nm / ratio
    if mode in ("bench", "bench_loaded"):
        params, inputs = {"drive_mode": 1, "load_mode": 1}, (lambda t: bench_inputs(spec))
        if mode == "bench_loaded":
            params["start_loaded"] = 1
    elif mode == "cosim_link":
        params = {"drive_mode": 0, "load_mode": 2}
        inputs = (lambda t: {"tau_in": tau * (1 + math.sin(300 * t)), "tau_link": -0.5 * spec.default_load_nm,
                             "phi_out": 0.5 * w_out * t * t * 100, "w_out": w_out * t * 100})
    else:
        params = {"drive_mode": 0, "load_mode": 0}
        inputs = (lambda t: {"tau_in": tau, "phi_out": w_out * t, "w_out": w_out})
    a, b = _pair(both, inputs(0.0) if mode == "bench_loaded" else None, **params)
    if mode == "bench_loaded":     # static balance at the start: the flange carries the brake torque
        tau_load = inputs(0.0)["tau_load"]
        assert a.get("tau_out")[0] == pytest.approx(tau_load, rel=1e-9) and b.get("tau_out") == a.get("tau_out")
    # with every extra output of the reducer
    names = BENCH_OUT + tuple(o.name for o in native_outputs(spec))
    assert len(names) > len(BENCH_OUT)
    try:
        ra, rb = run(a, 150, 1e-4, inputs, names=names), run(b, 150, 1e-4, inputs, names=names)
        assert np.abs(ra[:, 0]).max() > 0.1 * spec.default_load_nm     # the mesh carries load
        np.testing.assert_array_equal(rb, ra)
        assert a.get("output_stiffness", "input_inertia", "flange_inertia", "lost_motion") == \
            b.get("output_stiffness", "input_inertia", "flange_inertia", "lost_motion")
    finally:
        a.close()
        b.close()


def _fine_run(both, n, params) -> np.ndarray:
    """The Python FMU's bench run at 1/100 of the reducer's tolerance: the
    reference that measures an integration's error at the default one."""
    spec, _, _, py, py_dir = both
    i = Instance(py, py_dir)
    try:
        i.init(tolerance=spec.default_tol / 100.0, **params)
        return run(i, n, 1e-4, lambda t: bench_inputs(spec))
    finally:
        i.close()


def assert_within_integration_error(ra, rb, fine):
    """rb (native, rules applied to the built model) against ra (Python FMU,
    rebuilt at the values): the two are separate integrations of equal
    equations at the same tolerance, so they may differ by twice an
    integration's error; ra's own error is measured against the fine run.
    Columns in units of their largest value."""
    scale = np.abs(ra).max(axis=0) + 1e-12
    err = (np.abs(ra - fine) / scale).max()
    diff = (np.abs(rb - ra) / scale).max()
    assert diff <= 3.0 * err + 1e-9, (diff, err)


@pytest.mark.parametrize("factor", [0.3, 3.0])
def test_study_scales_are_tunable_and_match_the_python_fmu(both, factor):
    """stiffness_scale, backlash_scale and te_scale at ``factor`` x their
    built values in the native FMU (power laws on its built model) give the
    Python FMU's bench run (which rebuilds the model) to integration accuracy,
    and the calculated parameters scale as the contract says: output
    stiffness x s, lost motion x the backlash scale; at the built scales the
    run is the built one bit for bit (test above)."""
    spec = both[0]
    study = {"stiffness_scale": factor, "backlash_scale": factor, "te_scale": factor}
    params = {"drive_mode": 1, "load_mode": 1, **study}
    a, b = _pair(both, **params)
    ref_a, ref_b = _pair(both, drive_mode=1, load_mode=1)
    calc = ("output_stiffness", "lost_motion")
    try:
        assert b.get(*study) == list(study.values())
        ra = run(a, 60, 1e-4, lambda t: bench_inputs(spec))
        rb = run(b, 60, 1e-4, lambda t: bench_inputs(spec))
        r0 = run(ref_b, 60, 1e-4, lambda t: bench_inputs(spec))
        assert_within_integration_error(ra, rb, _fine_run(both, 60, params))
        scale = np.abs(ra).max(axis=0) + 1e-12
        assert np.abs(rb - r0).max(axis=0)[BENCH_OUT.index("te")] > 100 * spec.default_tol * scale[BENCH_OUT.index("te")]
        k, lm = b.get(*calc)
        k0, lm0 = ref_b.get(*calc)
        assert k == pytest.approx(factor * k0, rel=1e-12) and lm == pytest.approx(factor * lm0, rel=1e-12)
        # the Python FMU's lost motion is two static solves of the rebuilt model
        # (the backlash-alone swing less the elastic one, to 1e-5 of itself)
        k_py, lm_py = a.get(*calc)
        assert k_py == pytest.approx(k, rel=1e-9) and lm_py == pytest.approx(lm, rel=1e-4)
    finally:
        for i in (a, b, ref_a, ref_b):
            i.close()


@pytest.mark.parametrize("factor", [0.3, 3.0])
def test_j_load_is_tunable_and_follows_the_python_fmu(both, factor):
    """J_load is a parameter of every native FMU: it enters the masses (the
    mass matrix and what follows from it are recomputed) and, on the
    planetary and the ring-plate, the damping coefficients set from reduced
    inertias (c^2 a Moebius function of J_load, with their share of Radau's
    damping matrix). A bench run at 0.3 and 3 x the built value (outside the
    build's fitting probes, 0.5 and 2 x) gives the Python FMU's to
    integration accuracy, and the flange inertia changes by the difference."""
    spec, nat, nat_dir = both[:3]
    i = Instance(nat, nat_dir)
    try:
        assert i.md.modelVariables[i.vr["J_load"]].causality == "parameter"
    finally:
        i.close()
    J0 = spec.build({}).params["J_load"]
    params = {"drive_mode": 1, "load_mode": 1, "J_load": factor * J0}
    a, b = _pair(both, **params)
    ref = Instance(nat, nat_dir)
    ref.init(drive_mode=1, load_mode=1)
    try:
        ra = run(a, 60, 1e-4, lambda t: bench_inputs(spec))
        rb = run(b, 60, 1e-4, lambda t: bench_inputs(spec))
        assert_within_integration_error(ra, rb, _fine_run(both, 60, params))
        (fl,), (fl0,) = b.get("flange_inertia"), ref.get("flange_inertia")
        assert fl == pytest.approx(fl0 + (factor - 1) * J0, rel=1e-12)
        assert a.get("flange_inertia")[0] == pytest.approx(fl, rel=1e-12)
    finally:
        for x in (a, b, ref):
            x.close()


def test_law_parameters_are_tunable_and_follow_the_python_fmu(both):
    """The law parameters a reducer declares (mesh efficiencies, friction
    coefficients, contact onsets: ModelBuilder.tunable) are parameters of its native FMU,
    not constants; changed, a bench run gives the Python FMU's (which
    rebuilds the model) within the Python FMU's own integration error. A
    reducer that declares none keeps them constants."""
    spec, nat, nat_dir = both[:3]
    m = spec.build({"drive_mode": 1, "load_mode": 1})
    i = Instance(nat, nat_dir)
    try:
        causality = {n: i.md.modelVariables[i.vr[n]].causality for n in m.tunables}
    finally:
        i.close()
    assert all(c == "parameter" for c in causality.values()), causality
    if not m.tunables:
        pytest.skip(f"{spec.name} declares no law parameter at its defaults")
    p = m.params
    hi = {q.name: q.hi for q in spec.all_params}
    laws = {n: (1.0 - (1.0 - p[n]) * 3.0 if n == "efficiency" and p[n] < 1.0 else
                0.9 if n == "efficiency" else (3.0 * p[n] if p[n] > 0 else 0.1 * min(1.0, hi[n])))
            for n in m.tunables}
    params = {"drive_mode": 1, "load_mode": 1, **laws}
    a, b = _pair(both, **params)
    ref = Instance(nat, nat_dir)
    ref.init(drive_mode=1, load_mode=1)
    try:
        assert b.get(*laws) == list(laws.values())
        ra = run(a, 60, 1e-4, lambda t: bench_inputs(spec))
        rb = run(b, 60, 1e-4, lambda t: bench_inputs(spec))
        assert_within_integration_error(ra, rb, _fine_run(both, 60, params))
        r0 = run(ref, 60, 1e-4, lambda t: bench_inputs(spec))
        e_loss = BENCH_OUT.index("E_loss")
        assert rb[-1, e_loss] > 1.1 * r0[-1, e_loss]     # more loss: the change took effect
    finally:
        for x in (a, b, ref):
            x.close()


def host_binary(tmp_path_factory):
    """tests/c_host/fmi2_host.c built with gcc (with AddressSanitizer when the
    toolchain has it: heap misuse inside the FMU then aborts the host)."""
    src = __file__.rsplit("/", 1)[0] + "/c_host/fmi2_host.c"
    out = tmp_path_factory.mktemp("host") / "fmi2_host"
    base = ["gcc", "-std=c99", "-O2", "-I", str(fmi_headers()), src, "-ldl", "-o", str(out)]
    asan = subprocess.run(base[:2] + ["-fsanitize=address"] + base[2:], capture_output=True)
    if asan.returncode != 0:
        subprocess.run(base, check=True)
    return out, asan.returncode == 0


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    return host_binary(tmp_path_factory)


def host_run(host, both, t_end, H, params, inputs, outputs, repeat=1, env=None):
    spec, nat, nat_dir, _, _ = both
    i = Instance(nat, nat_dir)
    vr, types = i.vr, i.types
    i.close()
    args = [str(host[0]), str(nat_dir), spec.fmu_name, repr(t_end), repr(H), "--repeat", str(repeat)]
    args += [f"{vr[k]}=i:{v}" if types[k] == "Integer" else f"{vr[k]}={v!r}"
             for k, v in {**params, **inputs}.items()]
    args += ["--"] + [str(vr[o]) for o in outputs]
    proc = subprocess.run(args, capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.split("\n")
    vals = [float(line.split()[1]) for line in lines[:len(outputs)]]
    rss = [int(x) for x in lines[len(outputs)].split()[1:]]
    return vals, rss


def host_equals_fmpy(host, both, params, repeat):
    """The plain C host's outputs after 2 ms of the bench (``repeat``
    instantiate-run-free cycles) equal fmpy's run through the same points."""
    inputs = bench_inputs(both[0])
    vals, _ = host_run(host, both, 0.002, 1e-4, params, inputs, BENCH_OUT, repeat=repeat)
    i = Instance(both[1], both[2])
    try:
        i.init(inputs=inputs, **params)
        ref = run(i, 20, 1e-4)[-1]
    finally:
        i.close()
    assert vals == list(ref)


def test_plain_c_host_loads_runs_and_frees_100_times(host, both):
    """No Python in the host's process; 100 instantiate-run-free cycles (under
    AddressSanitizer where available); the outputs equal fmpy's run of the
    same FMU through the same communication points."""
    host_equals_fmpy(host, both, {"drive_mode": 1, "load_mode": 1}, repeat=100)


def test_plain_c_host_runs_the_tuned_and_loaded_start(host, both):
    """The run-time model changes (study scales, J_load where tunable) and the
    static-equilibrium start in the plain C host: 20 cycles (under
    AddressSanitizer where available), outputs equal to fmpy's run."""
    spec = both[0]
    i = Instance(both[1], both[2])
    j_tunable = i.md.modelVariables[i.vr["J_load"]].causality == "parameter"
    i.close()
    params = {"drive_mode": 1, "load_mode": 1, "start_loaded": 1, "stiffness_scale": 1.5,
              "backlash_scale": 0.5, "te_scale": 2.0}
    if j_tunable:
        params["J_load"] = 2.0 * spec.build({}).params["J_load"]
    host_equals_fmpy(host, both, params, repeat=20)


def test_million_steps_without_memory_growth_and_repeatable(host, native_fmus, tmp_path):
    """10^6 doSteps of 0.1 ms of the compact reducer at its bench point: peak
    resident memory grows by less than 10 MB after the first 1 %, and a
    second run gives the same outputs bit for bit."""
    spec, nat = reducers.get("compact"), native_fmus["compact"]
    case = (spec, nat, extract(str(nat), unzipdir=str(tmp_path / "x")), None, None)
    params, inputs = {"drive_mode": 1, "load_mode": 1}, bench_inputs(spec)
    env = {"ASAN_OPTIONS": "detect_leaks=1"}
    v1, rss = host_run(host, case, 100.0, 1e-4, params, inputs, BENCH_OUT, env=env)
    v2, _ = host_run(host, case, 100.0, 1e-4, params, inputs, BENCH_OUT, env=env)
    assert v1 == v2
    assert rss[1] - rss[0] < 10 * 1024
    assert abs(v1[2] - inputs["w_in_ref"]) < 1e-9 * inputs["w_in_ref"]   # the source held its speed


def test_state_round_trip_and_restore_in_a_fresh_instance(both):
    """Saved after 100 steps, restored, 200 steps: equal to the run that never
    saved, bit for bit (Radau's carried Jacobian, factorisations and stages
    travel with the state), in this instance and, deserialised, in another."""
    spec, nat, nat_dir, _, _ = both
    a, b, ref = Instance(nat, nat_dir), Instance(nat, nat_dir), Instance(nat, nat_dir)
    try:
        params = {"drive_mode": 1, "load_mode": 1, "start_loaded": 1}
        for i in (a, ref):
            i.init(**params)
            i.set(**bench_inputs(spec))
            run(i, 100, 1e-4)
        uninterrupted = run(ref, 200, 1e-4, t0=100e-4)
        saved = a.s.getFMUstate()
        blob = a.s.serializeFMUstate(saved)
        first = run(a, 200, 1e-4, t0=100e-4)
        np.testing.assert_array_equal(first, uninterrupted)
        a.s.setFMUstate(saved)
        np.testing.assert_array_equal(run(a, 200, 1e-4, t0=100e-4), uninterrupted)
        b.init(**params)                   # a fresh instance continues from the serialised state
        b.s.setFMUstate(b.s.deSerializeFMUstate(blob))
        np.testing.assert_array_equal(run(b, 200, 1e-4, t0=100e-4), uninterrupted)
        a.s.freeFMUstate(saved)
        with pytest.raises(FMICallException):
            b.s.deSerializeFMUstate(blob[:100])
    finally:
        a.close()
        b.close()
        ref.close()


def test_two_instances_with_different_settings_are_independent(both):
    spec, nat, nat_dir, _, _ = both
    alone = []
    for tol in (1e-5, 1e-8):
        i = Instance(nat, nat_dir)
        i.init(drive_mode=1, load_mode=1, tolerance=tol)
        i.set(**bench_inputs(spec))
        alone.append(run(i, 40, 1e-4))
        i.close()
    a, b = Instance(nat, nat_dir), Instance(nat, nat_dir)
    try:
        for i, tol in ((a, 1e-5), (b, 1e-8)):
            i.init(drive_mode=1, load_mode=1, tolerance=tol)
            i.set(**bench_inputs(spec))
        rows_a, rows_b = [], []
        for k in range(40):                 # interleaved steps
            rows_a.append(run(a, 1, 1e-4, t0=k * 1e-4)[0])
            rows_b.append(run(b, 1, 1e-4, t0=k * 1e-4)[0])
        np.testing.assert_array_equal(np.array(rows_a), alone[0])
        np.testing.assert_array_equal(np.array(rows_b), alone[1])
        assert not np.array_equal(alone[0], alone[1])     # the settings do differ in the outputs
    finally:
        a.close()
        b.close()


@pytest.mark.parametrize("name", INPUT_NAMES)
@pytest.mark.parametrize("bad", NON_FINITE)
def test_non_finite_input_is_rejected_and_named(inst, name, bad):
    check_non_finite_input(inst, name, bad)


@pytest.mark.parametrize("h", BAD_STEP_SIZES)
def test_bad_step_size_is_discarded(inst, h):
    check_bad_step_size(inst, h)


def test_communication_point_going_backwards_is_discarded(inst):
    check_backwards_communication_point(inst)


@pytest.mark.parametrize("name,value", TUNABLES_OUT_OF_RANGE)
def test_tunable_parameter_out_of_range_is_rejected_and_named(inst, name, value):
    check_tunable_out_of_range(inst, name, value)


def test_fixed_parameter_is_refused_with_how_to_bake_it(inst):
    inst.s.setupExperiment(startTime=0.0)
    (j,) = inst.get("rated_torque")
    inst.set(rated_torque=j)                       # its own value is accepted
    set_rejected(inst, rated_torque=2 * j)
    assert inst.get("rated_torque")[0] == j
    assert any("rated_torque" in m and "--set rated_torque=" in m for s, m in inst.log if s == 3)
    inst.s.enterInitializationMode()
    inst.s.exitInitializationMode()
    assert_step_refused(inst, "rated_torque")
    reset_and_reuse(inst)


def test_start_loaded_without_an_equilibrium_is_reported(inst):
    check_no_equilibrium(inst)


@pytest.mark.parametrize("factor", [1.5, 1e7], ids=["1.5x_peak", "far_beyond"])
def test_overload_sets_the_status_and_names_the_torque(inst, factor):
    check_overload(inst, inst.spec, factor)


def test_parameter_change_after_initialization_is_refused(inst):
    inst.init()
    set_rejected(inst, tolerance=1e-4)
    assert any("tolerance" in m and "after initialization" in m for _, m in inst.log)
    assert_step_refused(inst, "tolerance")
    reset_and_reuse(inst)


def test_baked_variant_carries_its_values(tmp_path):
    spec = reducers.get("compact")
    p = build_native(spec, tmp_path, values={"J_load": 0.2}, name="CompactHeavy")
    d = extract(str(p), unzipdir=str(tmp_path / "x"))
    i = Instance(p, d)
    try:
        assert i.get("J_load") == [0.2]
    finally:
        i.close()
    assert validate(p) == []
    shutil.rmtree(d)
    with pytest.raises(ValueError, match="identifier"):
        build_native(spec, tmp_path, name="not-valid")


def test_libcosim_and_fmpy_give_the_same_bench_run(both):
    """libcosim (the Open Simulation Platform's co-simulation library, through
    libcosimpy) loads the native FMU and runs the loaded bench case (the
    reducer's bench point) to the same outputs as fmpy. libcosim counts time
    in integer nanoseconds and hands the FMU t_k = (k dt_ns) / 1e9 and
    H_k = t_(k+1) - t_k (its to_double_time_point / to_double_duration); fmpy
    is driven through the same points, so the two agree bit for bit (with
    fmpy's own k H the rattling starts of the DDR and the ring-plate drift
    apart by 0.5 % within 20 ms: the impacts amplify last-bit differences)."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    spec, nat, nat_dir, _, _ = both
    params, inputs = {"drive_mode": 1, "load_mode": 1}, bench_inputs(spec)
    names = ("tau_out", "te", "w_load", "tau_motor", "E_loss")
    dt_ns, n = 100_000, 200                       # 0.1 ms, 0.02 s
    i = Instance(nat, nat_dir)
    try:
        i.init(inputs=inputs, **params)
        for k in range(n):
            t0, t1 = (k * dt_ns) / 1e9, ((k + 1) * dt_ns) / 1e9
            i.s.doStep(currentCommunicationPoint=t0, communicationStepSize=t1 - t0)
        ref = np.array(i.get(*names))
        vr = i.vr
    finally:
        i.close()
    log_output_level(CosimLogLevel.WARNING)
    ex = CosimExecution.from_step_size(step_size=dt_ns)
    k = ex.add_local_slave(CosimLocalSlave(fmu_path=str(nat), instance_name="reducer"))
    for name, v in params.items():
        ex.integer_initial_value(k, vr[name], v)
    for name, v in inputs.items():
        ex.real_initial_value(k, vr[name], v)
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    assert ex.simulate_until(target_time=n * dt_ns)
    got = np.array(obs.last_real_values(slave_index=k, variable_references=[vr[n] for n in names]))
    assert ref[4] > 0.0                          # the run dissipated energy: it was loaded
    np.testing.assert_array_equal(got, ref)


def test_different_native_fmus_coexist_in_one_process(native_fmus, tmp_path):
    """Every native FMU loaded in one process, stepped in turn: each gives
    what it gives alone."""
    specs = {s.name: s for s in NATIVE}
    dirs = {n: extract(str(p), unzipdir=str(tmp_path / n)) for n, p in native_fmus.items()}

    def start(name):
        i = Instance(native_fmus[name], dirs[name])
        i.init(inputs=bench_inputs(specs[name]), drive_mode=1, load_mode=1)
        return i

    alone = {}
    for name in native_fmus:
        i = start(name)
        alone[name] = run(i, 20, 1e-4)
        i.close()
    insts = {name: start(name) for name in native_fmus}
    try:
        rows = {name: [] for name in insts}
        for k in range(20):
            for name, i in insts.items():
                rows[name].append(run(i, 1, 1e-4, t0=k * 1e-4)[0])
        for name in insts:
            np.testing.assert_array_equal(np.array(rows[name]), alone[name], err_msg=name)
    finally:
        for i in insts.values():
            i.close()


def test_native_planetary_carries_the_accelerometers_and_runs_the_test_matrix(native_fmus, reducer_fmus):
    """Every extra output is computed by the co-simulation layer, so the
    native planetary has the housing accelerations (step means) and the
    load-sharing factors, and the paper's test matrix runs through it with
    the Python FMU's numbers."""
    from reducer_fmu.bench import matrix
    from fmpy import read_model_description
    names = {v.name for v in read_model_description(str(native_fmus["planetary"])).modelVariables}
    assert {"housing1.ax", "housing1.ay", "housing2.ax", "housing2.ay", "stage1.load_sharing1",
            "stage2.load_sharing3"} <= names
    kw = dict(speeds_rpm=[1000.0], loads_nm=[30.0], duration=0.02, progress=False)
    nat, py = matrix(native_fmus["planetary"], **kw)[0], matrix(reducer_fmus["planetary"], **kw)[0]
    for k in ("housing1.ax", "housing1.ay", "housing2.ax"):
        assert nat["extra"][k]["pp"] > 0.0 and nat["extra"][k] == py["extra"][k]
    assert nat["te_pp_arcmin"] == py["te_pp_arcmin"] > 0.0
