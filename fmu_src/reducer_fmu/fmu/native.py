"""Native FMUs: the engine's C core and co-simulation layer with the thin
FMI 2.0 shell ``fmu/csrc/fmi2_reducer.c``, no Python in the importer's
process; and the model file that layer reads (:func:`model_bytes`), which
the Python FMU writes for its one built model too (:func:`built_model_bytes`).

``build_native(spec)`` writes ``<dest>/<Name>.fmu`` with
``binaries/linux64/<Name>.so`` compiled by gcc on this machine,
``sources/`` (so another platform can compile it: the C files listed in
modelDescription's SourceFiles, plus the FMI 2.0 headers from the
importer) and ``resources/model.bin``: the variable table and one packed
model for every (drive_mode, load_mode) the reducer builds, with its ports,
ratio, kinematics, orbits and calculated parameters.

Physical parameters are fixed when the FMU is built (``values``: e.g.
``reducer-fmu build --native compact --set K1=8e4``) and declared as
constants (causality local, variability constant); drive_mode, load_mode,
tolerance, max_step, start_loaded, J_load and the contract's study scales
(stiffness_scale, backlash_scale, te_scale) stay tunable parameters. Setting a constant to
another value is refused with a log line that says how to bake a variant.

A study scale reaches the packed model through power laws the build derives
and verifies (:func:`study_rules`): every entry of each variant's float
buffer, and its step limit and calculated parameters, is its built value
times ``(scale / built scale) ** p`` with p in {-1, -1/2, 0, 1/2, 1} (a
stiffness x s, a damping coefficient x sqrt(s), a deflection scale / s, the
step limit / sqrt(s), ...), checked against models built at other values of
each scale and at all three changed together. The layer applies them at
initialisation; at the built values it uses the built buffer unchanged. A
scale whose model does not follow power laws stays a constant (the build says
which entry broke them).

J_load stays a parameter where it enters the packed model through the
masses and the damping coefficients set from them (:func:`j_load_rules`):
affine entries, damping coefficients by c^2 = c0^2 (1 + beta dJ) / (1 + delta
dJ) with their share of the implicit integrators' damping matrix, plus the
inverse mass matrix, the velocity error scales and the step limit, which the
layer recomputes from the mass matrix (csrc/reducer_mass.c), all checked
against rebuilt models.

Every extra output of the reducer (``ReducerSpec.outputs``) is data (a
``StateOutput``: kind and parameters) that the co-simulation layer computes,
as in the Python FMU.
"""
from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np

from ..engine import ccore
from ..reducers.contract import coupling, lost_motion
from .build import complete_model_description
from .ports import CALCULATED, INPUTS, OUTPUTS, Var, param_var, solver_params

NATIVE_DIR = Path(__file__).resolve().parent / "csrc"
WRAPPER = NATIVE_DIR / "fmi2_reducer.c"
MAGIC = 0x52434D4F44454C31        # "RCMODEL1"
(ROLE_INPUT, ROLE_OUTPUT, ROLE_SOLVER, ROLE_MODE, ROLE_FIXED_REAL, ROLE_FIXED_INT, ROLE_CALC,
 ROLE_EXTRA_REAL, ROLE_EXTRA_INT, ROLE_STUDY, ROLE_JLOAD) = range(11)
FORMAT = 6
MODES = ("drive_mode", "load_mode", "start_loaded")
SOLVER = ("tolerance", "max_step")
STUDY = ("stiffness_scale", "backlash_scale", "te_scale")
EXPONENTS = (-1.0, -0.5, 0.0, 0.5, 1.0)
PROBES = (0.1, 0.5, 2.0, 10.0)          # scale / built scale, where inside the range
COMBINED = (1.7, 0.6, 1.3)              # all three changed together
RULE_RTOL = 1e-11
J_PROBES = (0.5, 2.0, 4.0)              # J_load / built J_load: fitted at the first two
DERIVED = ("minv", "vel_scale")         # rebuilt from the mass matrix (csrc/reducer_mass.c)
DERIVED_RTOL = 1e-9


class NotPowerLaw(ValueError):
    """A study scale changes an entry of the model other than by a power law."""


def fmi_headers() -> Path:
    """The FMI 2.0 headers fmpy ships (Modelica Association, BSD-2-Clause)."""
    import fmpy
    d = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (d / "fmi2Functions.h").exists():
        raise FileNotFoundError(f"fmi2Functions.h not found in {d} (fmpy installation)")
    return d


def native_outputs(spec) -> tuple:
    """The reducer's extra outputs, in the order the model file carries them."""
    return tuple(spec.outputs)


def native_variables(spec, study=STUDY, j_load=True):
    """(Var, role, index) for each FMI variable in value-reference order;
    ``study``: the study scales the FMU keeps tunable; ``j_load``: whether
    J_load is."""
    rows = [(v, ROLE_INPUT, k) for k, v in enumerate(INPUTS)]
    rows += [(v, ROLE_OUTPUT, k) for k, v in enumerate(OUTPUTS)]
    rows += [(Var(o.name, "output", o.unit, o.description, display=o.display, integer=o.integer),
              ROLE_EXTRA_INT if o.integer else ROLE_EXTRA_REAL, k)
             for k, o in enumerate(native_outputs(spec))]
    for p in spec.all_params + solver_params(spec):
        v = param_var(p)
        if p.name in MODES:
            rows.append((v, ROLE_MODE, MODES.index(p.name)))
        elif p.name in SOLVER:
            rows.append((v, ROLE_SOLVER, SOLVER.index(p.name)))
        elif p.name in study:
            rows.append((v, ROLE_STUDY, STUDY.index(p.name)))
        elif p.name == "J_load" and j_load:
            rows.append((v, ROLE_JLOAD, 0))
        else:
            rows.append((v, ROLE_FIXED_INT if v.integer else ROLE_FIXED_REAL, 0))
    rows += [(v, ROLE_CALC, k) for k, v in enumerate(CALCULATED)]
    return rows


def _variants(spec, values):
    """Every (drive_mode, load_mode) model the reducer builds with ``values``."""
    table = {p.name: p for p in spec.all_params}
    out = []
    for dm in range(int(table["drive_mode"].lo), int(table["drive_mode"].hi) + 1):
        for lm in range(int(table["load_mode"].lo), int(table["load_mode"].hi) + 1):
            out.append((dm, lm, spec.build({**values, "drive_mode": dm, "load_mode": lm})))
    return out


def _scalars(m, lm: float) -> np.ndarray:
    """What the co-simulation layer reads of a variant besides its buffers: the step limit
    and the calculated parameters (in N_CALC order)."""
    c = coupling(m)
    return np.array([m.h_max, c.stiffness, c.input_inertia, c.flange_inertia, lm])


def _fields(I, nF: int):
    """Per entry of the float buffer: its field's name and index in it."""
    from ..engine.model import ModelArrays
    names, index = np.empty(nF, dtype=object), np.zeros(nF, dtype=int)
    for k, name in enumerate(ModelArrays._fields):
        off, n, buf = (int(x) for x in I[3 * k:3 * k + 3])
        if buf == 0:
            names[off:off + n] = name
            index[off:off + n] = np.arange(n)
    return names, index


def _within(x, ref, names, rtol: float, exempt=()) -> np.ndarray:
    """Mask of the entries of x equal to ref, or within rtol of the largest
    entry of their field in either (``names``: each entry's field), or in an
    ``exempt`` field."""
    size = np.zeros(x.size)
    for name in set(names):
        sel = names == name
        size[sel] = max(np.abs(x[sel]).max(initial=0.0), np.abs(ref[sel]).max(initial=0.0))
    with np.errstate(invalid="ignore"):
        return (x == ref) | (np.abs(x - ref) <= rtol * size) | np.isin(names, list(exempt))


def _exponents(x0, xr: dict, what, field=None, weights=()) -> np.ndarray:
    """Per entry the exponent p with xr[r] = x0 * r**p for every probe r, to
    RULE_RTOL of the largest entry of its field (``field``: each entry's field
    name). Entries of the fields in ``weights`` (the error-control scales,
    which the builder takes as the min/max of several deflection scales) get
    the exponent they follow at 2 x the built value, unchecked."""
    x0 = np.asarray(x0, dtype=float)
    field = np.array(["scalar"] * x0.size, dtype=object) if field is None else field
    p = np.zeros(x0.size)
    r2 = 2.0 if 2.0 in xr else max(xr, key=lambda r: abs(np.log(r)))
    with np.errstate(divide="ignore", invalid="ignore"):
        est = np.log(np.abs(xr[r2] / x0)) / np.log(r2)
    for i in np.flatnonzero((x0 != 0.0) & np.isfinite(x0) & np.isfinite(est)):
        p[i] = min(EXPONENTS, key=lambda e: abs(e - est[i]))
    for r, x in xr.items():
        ok = _within(x, x0 * np.power(r, p), field, RULE_RTOL, weights)
        if not ok.all():
            i = int(np.flatnonzero(~ok)[0])
            raise NotPowerLaw(f"{what(i)}: {x0[i]!r} at the built value, {x[i]!r} at {r:g} x it "
                              f"(not {x0[i]!r} x {r:g}**p for p in {EXPONENTS})")
    return p


WEIGHTS = ("pos_scale", "vel_scale")


def study_rules(spec, values: dict, variants, scalars):
    """The study scales' power laws (module docstring): ({name: [per variant
    exponents of F]}, {name: [per variant exponents of the scalars]}) for the
    scales that follow them, and {name: reason} for those that stay constant.
    ``scalars``: each variant's :func:`_scalars`."""
    resolved = dict(variants[0][2].params)
    table = {p.name: p for p in spec.all_params}
    rules, srules, fixed = {}, {}, {}
    for name in STUDY:
        s0 = resolved[name]
        if not s0 > 0.0:
            fixed[name] = f"built at {name} = {s0:g}: a power law cannot leave 0"
            continue
        probes = [r for r in PROBES if table[name].lo <= s0 * r <= table[name].hi]
        try:
            per_f, per_s = [], []
            lms = {r: lost_motion(spec, {**values, name: s0 * r}) for r in probes}
            for (dm, lm_, m), s0_ in zip(variants, scalars):
                F0, I0 = m.packed
                Fr, Sr = {}, {}
                for r in probes:
                    mr = spec.build({**values, "drive_mode": dm, "load_mode": lm_, name: s0 * r})
                    if not np.array_equal(mr.packed[1], I0) or mr.packed[0].size != F0.size:
                        raise NotPowerLaw(f"the model's layout changes with {name}")
                    Fr[r], Sr[r] = mr.packed[0], _scalars(mr, lms[r])
                names, idx = _fields(I0, F0.size)
                per_f.append(_exponents(F0, Fr, lambda i: f"{name}: {names[i]}[{idx[i]}]", names,
                                        WEIGHTS))
                per_s.append(_exponents(s0_, Sr, lambda i: f"{name}: scalar {i}"))
            rules[name], srules[name] = per_f, per_s
        except NotPowerLaw as e:
            fixed[name] = str(e)
    if rules:                     # every tunable scale changed at once
        change = {n: resolved[n] * c for n, c in zip(STUDY, COMBINED) if n in rules}
        for k, (dm, lm_, m) in enumerate(variants):
            F = spec.build({**values, **change, "drive_mode": dm, "load_mode": lm_}).packed[0]
            names, idx = _fields(m.packed[1], F.size)
            pred = m.packed[0].copy()
            for n in rules:
                pred = pred * np.power(change[n] / resolved[n], rules[n][k])
            try:
                _exponents(pred, {1.0: F}, lambda i: f"{names[i]}[{idx[i]}]", names, WEIGHTS)
            except NotPowerLaw as e:
                reason = f"the scales' power laws do not combine when {', '.join(rules)} change together: {e}"
                return {}, {}, {n: reason for n in STUDY}
    return rules, srules, fixed


def _close(x, ref, names) -> int:
    """Index of the first entry of x not within DERIVED_RTOL of ref (of its
    field's largest entry), -1 if none."""
    bad = np.flatnonzero(~_within(x, ref, names, DERIVED_RTOL))
    return int(bad[0]) if bad.size else -1


def _damping_rules(A, F0, built, J0, names, idx, fit):
    """J_load's rule for each damping coefficient it changes (c = 2 zeta
    sqrt(k m) with m a reduced or equivalent inertia that holds J_load):
    c(J)^2 = c0^2 (1 + beta x) / (1 + delta x), x = J - J0, fitted at the
    probes ``fit``, and where the implicit integrators' damping matrix lin_C
    holds it, that element's pattern (the sum of its gradients' outer
    products, as elements.damping_matrix assembles it). Returns [(F index,
    beta, delta, lin_C F indices, pattern values)] or a reason string."""
    from ..engine import elements
    damp = np.flatnonzero(names == "el_damp")
    lin_c = np.flatnonzero(names == "lin_C")
    n = A.mass.shape[0]
    out = []
    for i in damp:
        Fr = {r: built[r].packed[0][i] for r in fit}
        if all(v == F0[i] for v in Fr.values()):
            continue
        if not F0[i] > 0.0:
            return f"el_damp[{idx[i]}] changes with J_load from {F0[i]!r}"
        c0, (r1, r2) = F0[i] ** 2, fit
        x1, x2 = (r1 - 1.0) * J0, (r2 - 1.0) * J0
        c1, c2 = Fr[r1] ** 2, Fr[r2] ** 2
        M = np.array([[c1 * x1, -c0 * x1], [c2 * x2, -c0 * x2]])
        delta, beta = np.linalg.solve(M, [c0 - c1, c0 - c2])
        gi, gv = np.zeros(0, dtype=int), np.zeros(0)
        if lin_c.size:
            e = int(idx[i])
            G = sum((np.outer(g, g) for g in elements.gradients(A, e, np.zeros(n))), np.zeros((n, n))).ravel()
            nz = np.flatnonzero(G)
            gi, gv = lin_c[nz], G[nz]
        out.append((int(i), float(beta), float(delta), gi, gv))
    return out


def _predict_j(F0, slope, drules, dJ):
    """The float buffer at J_load = J0 + dJ by the rules (as apply_study in
    engine/csrc/reducer_cosim.c): affine entries, then each damping rule with
    its lin_C pattern."""
    F = F0 + dJ * slope
    for i, beta, delta, gi, gv in drules:
        c = F[i] * np.sqrt((1.0 + beta * dJ) / (1.0 + delta * dJ))
        F[gi] += (c - F[i]) * gv
        F[i] = c
    return F


def j_load_rules(spec, values: dict, variants, scalars):
    """How J_load enters each variant: (rules, None) with per variant (F
    entries and their slopes dF/dJ, the damping rules (:func:`_damping_rules`),
    the calculated parameters' slopes, the free block and the diagonal of the
    stiffness at every element's largest slope), or (None, reason) when
    J_load must stay a constant. The masses are affine in J_load, the damping
    coefficients follow their rule; both are fitted at 0.5 and 2 x the built
    value and checked there and at 4 x; minv, vel_scale and the step limit
    follow from the mass matrix (csrc/reducer_mass.c), whose result is
    checked against the rebuilt models too. ``scalars``: each variant's
    :func:`_scalars`."""
    from ..engine import elements
    J0 = float(variants[0][2].params["J_load"])
    p = {q.name: q for q in spec.all_params}["J_load"]
    probes = [r for r in J_PROBES if (J0 * r > p.lo or (not p.lo_open and J0 * r == p.lo)) and J0 * r <= p.hi]
    if not (J0 > 0.0 and len(probes) == len(J_PROBES)):
        return None, f"built at J_load = {J0:g}: no room to probe it"
    fit = J_PROBES[:2]
    lms = {r: lost_motion(spec, {**values, "J_load": J0 * r}) for r in probes}
    rules = []
    for (dm, lm_, m), sc in zip(variants, scalars):
        F0, I0 = m.packed
        names, idx = _fields(I0, F0.size)
        built = {r: spec.build({**values, "drive_mode": dm, "load_mode": lm_, "J_load": J0 * r})
                 for r in probes}
        if any(not np.array_equal(b.packed[1], I0) for b in built.values()):
            return None, "the model's layout changes with J_load"
        r2 = fit[1]
        F2 = built[r2].packed[0]
        with np.errstate(invalid="ignore"):
            slope = np.where(F2 == F0, 0.0, (F2 - F0) / ((r2 - 1.0) * J0))
        slope[np.isin(names, DERIVED + ("el_damp", "lin_C"))] = 0.0
        A = m.arrays
        drules = _damping_rules(A, F0, built, J0, names, idx, fit)
        if isinstance(drules, str):
            return None, drules
        s0 = sc[1:]
        cslope = (_scalars(built[r2], lms[r2])[1:] - s0) / ((r2 - 1.0) * J0)
        K = elements.stiffness_matrix(A, use_max=True)
        free = A.prescribed == 0
        K_ff, K_diag = K[np.ix_(free, free)].copy(), np.diag(K).copy()
        for r, b in built.items():
            F = _predict_j(F0, slope, drules, (r - 1.0) * J0)
            core = ccore.CoreModel(F, I0, name=m.name, method=m.method)
            st, _, h = core.mass_derived(K_ff, K_diag)
            bad = _close(F, b.packed[0], names)
            if st != 0 or bad >= 0:
                where = f"{names[bad]}[{idx[bad]}]" if bad >= 0 else "the mass matrix"
                return None, (f"{where} does not follow J_load affinely (masses), by its damping rule "
                              "or through the mass matrix")
            if abs(h - b.h_max) > DERIVED_RTOL * b.h_max:
                return None, "the step limit does not follow J_load through the mass matrix"
            calc = s0 + (r - 1.0) * J0 * cslope
            if _close(calc, _scalars(b, lms[r])[1:], np.array(["calc"] * 4, dtype=object)) >= 0:
                return None, "a calculated parameter is not affine in J_load"
        nz = np.flatnonzero(slope)
        rules.append((nz, slope[nz], drules, cslope, K_ff, K_diag))
    return rules, None


def _resolved(spec, values: dict) -> dict:
    """Start value of every parameter: the model's resolved values with
    ``values`` applied, and the solver settings (checked against their range)."""
    solver = {p.name: p for p in solver_params(spec)}
    model_values = {k: v for k, v in values.items() if k not in solver}
    out = dict(spec.build(model_values).params)
    out.update({k: solver[k].check(values.get(k, solver[k].default)) for k in solver})
    return out


def write_model_bin(path: Path, spec, values: dict, rows, variants, scalars, rules=None,
                    srules=None, jrules=None) -> dict:
    """resources/model.bin (:func:`model_bytes`); returns the start value of
    every parameter. ``scalars``: each variant's :func:`_scalars`."""
    resolved = _resolved(spec, values)
    path.write_bytes(model_bytes(spec, resolved, rows, variants, scalars, rules, srules, jrules))
    return resolved


def model_bytes(spec, resolved: dict, rows, variants, scalars, rules=None, srules=None,
                jrules=None) -> bytes:
    """The co-simulation model (the layout engine/csrc/reducer_cosim.c reads):
    the variable table with ``resolved`` start values, then each variant with
    its study and J_load rules."""
    rules, srules = rules or {}, srules or {}
    chunks = [np.array([MAGIC, FORMAT, len(rows)], dtype="<i8").tobytes(),
              ccore.radau_coefficients().astype("<f8").tobytes()]
    table = {p.name: p for p in spec.all_params + solver_params(spec)}
    for v, role, idx in rows:
        start = resolved.get(v.name, v.start) if v.causality == "parameter" else v.start
        name = v.name.encode()
        p = table.get(v.name)
        open_ = (int(p.lo_open) | 2 * int(p.hi_open)) if p is not None else 0
        chunks += [np.array([role, idx, open_], dtype="<i8").tobytes(),
                   np.array([start, v.lo, v.hi], dtype="<f8").tobytes(),
                   np.array([len(name)], dtype="<i8").tobytes(), name]
    chunks.append(np.array([len(variants)], dtype="<i8").tobytes())
    for k, ((dm, lm_, m), sc) in enumerate(zip(variants, scalars)):
        F, I = m.packed
        chunks.append(np.array([dm, lm_, m.n_dof, m.ports["input"], m.ports["flange"], F.size, I.size,
                                len(m.orbits), int(m.method == "radau")], dtype="<i8").tobytes())
        chunks.append(np.array([m.ratio, sc[0], m.params.get("J_load", 0.0), *sc[1:]], dtype="<f8").tobytes())
        extra = [o.value.record(m) for o in native_outputs(spec)]
        chunks.append(np.array([len(extra), *[x for kind, i, r in extra for x in (kind, len(i), len(r))],
                                *[x for _, i, _ in extra for x in i]], dtype="<i8").tobytes())
        chunks.append(np.array([x for *_, r in extra for x in r], dtype="<f8").tobytes())
        chunks.append(np.asarray(m.kinematics, dtype="<f8").tobytes())
        for o in m.orbits:
            chunks += [np.array([o.x, o.y, o.crank], dtype="<i8").tobytes(),
                       np.array([o.radius, o.phase], dtype="<f8").tobytes()]
        chunks += [F.astype("<f8").tobytes(), I.astype("<i8").tobytes()]
        rows_ = [(i, STUDY.index(n), rules[n][k][i]) for n in rules for i in np.flatnonzero(rules[n][k])]
        chunks.append(np.array([len(rows_), *[x for i, n, _ in rows_ for x in (i, n)]], dtype="<i8").tobytes())
        chunks.append(np.array([p for _, _, p in rows_], dtype="<f8").tobytes())
        sexp = np.zeros((5, len(STUDY)))
        for n in srules:
            sexp[:, STUDY.index(n)] = srules[n][k]
        chunks.append(sexp.astype("<f8").tobytes())
        if jrules is None:
            chunks.append(np.array([-1], dtype="<i8").tobytes())
        else:
            nz, sl, dr, cs, K_ff, K_diag = jrules[k]
            chunks += [np.array([nz.size, *nz], dtype="<i8").tobytes(), sl.astype("<f8").tobytes(),
                       np.asarray(cs, dtype="<f8").tobytes(), np.array([K_ff.shape[0]], dtype="<i8").tobytes(),
                       K_ff.astype("<f8").tobytes(), K_diag.astype("<f8").tobytes()]
            # damping rules: (F index, pattern size) pairs, (beta, delta) pairs, then the patterns
            chunks += [np.array([len(dr), *[x for i, _, _, gi, _ in dr for x in (i, gi.size)]], dtype="<i8").tobytes(),
                       np.array([x for _, b, d, _, _ in dr for x in (b, d)], dtype="<f8").tobytes(),
                       np.array([x for *_, gi, _ in dr for x in gi], dtype="<i8").tobytes(),
                       np.array([x for *_, gv in dr for x in gv], dtype="<f8").tobytes()]
    return b"".join(chunks)




def built_model_bytes(spec, model, solver: dict) -> bytes:
    """The co-simulation model of one built model with every parameter as
    built (the Python FMU's, rebuilt at each initialisation): its variant
    only, no rules; the calculated parameters are left to the caller (NaN)."""
    rows = native_variables(spec, study=(), j_load=False)
    p = model.params
    scalars = [np.array([model.h_max, *[np.nan] * 4])]
    return model_bytes(spec, {**p, **solver}, rows, [(p["drive_mode"], p["load_mode"], model)], scalars)


def _model_description(spec, name: str, rows, resolved: dict, sources) -> bytes:
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": name, "guid": "{" + _guid(spec, name) + "}",
        "description": f"{spec.description} (native: C core, physical parameters fixed at build)",
        "generationTool": "reducer-fmu native", "variableNamingConvention": "flat",
        "numberOfEventIndicators": "0"})
    cs = ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": name, "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "true", "canInterpolateInputs": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canNotUseMemoryManagementFunctions": "true",
        "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true",
        "providesDirectionalDerivative": "false"})
    files = ET.SubElement(cs, "SourceFiles")
    for f in sources:
        if f.endswith(".c"):
            ET.SubElement(files, "File", {"name": f})
    ET.SubElement(root, "DefaultExperiment", {"startTime": "0.0", "stopTime": "0.5",
                                              "stepSize": "0.0001"})
    mv = ET.SubElement(root, "ModelVariables")
    for vr, (v, role, _) in enumerate(rows):
        attrs = {"name": v.name, "valueReference": str(vr), "description": v.description,
                 "causality": v.causality}
        typ = {}
        if v.causality == "input":
            attrs["variability"] = "continuous"
            typ["start"] = repr(float(v.start))
        elif v.causality == "output":
            attrs["variability"] = "discrete" if v.integer else "continuous"
        elif v.causality == "calculatedParameter":
            attrs.update(variability="fixed", initial="calculated")
        elif role in (ROLE_FIXED_REAL, ROLE_FIXED_INT):
            # baked into the model: a constant the importer reads but cannot set
            attrs.update(causality="local", variability="constant", initial="exact")
            val = resolved.get(v.name, v.start)
            typ["start"] = str(int(val)) if v.integer else repr(float(val))
        else:
            attrs.update(variability="fixed", initial="exact")
            val = resolved.get(v.name, v.start)
            typ["start"] = str(int(val)) if v.integer else repr(float(val))
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        ET.SubElement(sv, "Integer" if v.integer else "Real", typ)
    ms = ET.SubElement(root, "ModelStructure")
    outs = ET.SubElement(ms, "Outputs")
    for vr, (v, _, _) in enumerate(rows):
        if v.causality == "output":
            ET.SubElement(outs, "Unknown", {"index": str(vr + 1)})
    return ET.tostring(root, "UTF-8", xml_declaration=True)


def _guid(spec, name) -> str:
    import hashlib
    h = hashlib.sha256(name.encode())
    for f in (*ccore.SOURCES, *ccore.HEADERS, WRAPPER):
        h.update(f.read_bytes())
    d = h.hexdigest()
    return f"{d[:8]}-{d[8:12]}-{d[12:16]}-{d[16:20]}-{d[20:32]}"


def compile_library(out: Path, name: str) -> None:
    """gcc: the FMI 2.0 shell, the layer and the core into one shared library exporting the fmi2 functions."""
    cmd = ["gcc", "-std=c99", "-O2", "-ffp-contract=off", "-fPIC", "-shared", "-fvisibility=default",
           "-I", str(ccore.HEADER.parent), "-I", str(fmi_headers()), str(WRAPPER),
           *map(str, ccore.SOURCES), "-lm", "-o", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"gcc failed to build {name}:\n{' '.join(cmd)}\n{proc.stderr}")


def build_native(spec, dest_dir, values: dict | None = None, name: str | None = None) -> Path:
    """Build ``<dest_dir>/<name or spec.fmu_name>.fmu`` (native) and return its path."""
    values = dict(values or {})
    name = name or spec.fmu_name
    if not name.isidentifier():
        raise ValueError(f"FMU name {name!r} must be a C identifier (letters, digits, _)")
    dest_dir = Path(dest_dir)
    dest_dir.mkdir(parents=True, exist_ok=True)
    out = dest_dir / f"{name}.fmu"
    model_values = {k: v for k, v in values.items() if k not in SOLVER}
    variants = _variants(spec, model_values)
    try:
        lm = lost_motion(spec, model_values)
    except Exception as e:           # the FMU must not carry a made-up number
        raise RuntimeError(f"{spec.fmu_name}: lost_motion could not be computed: {e}") from e
    scalars = [_scalars(m, lm) for _, _, m in variants]
    rules, srules, fixed = study_rules(spec, model_values, variants, scalars)
    jrules, why = j_load_rules(spec, model_values, variants, scalars)
    if why:
        fixed["J_load"] = why
    for n, why in fixed.items():
        print(f"note: {name}: {n} stays a constant in the native FMU ({why})", file=sys.stderr)
    rows = native_variables(spec, study=tuple(rules), j_load=jrules is not None)
    with tempfile.TemporaryDirectory(prefix="reducer_fmu_native_") as tmp:
        work = Path(tmp)
        (work / "resources").mkdir()
        (work / "binaries" / "linux64").mkdir(parents=True)
        (work / "sources").mkdir()
        resolved = write_model_bin(work / "resources" / "model.bin", spec, values, rows, variants, scalars,
                                   rules, srules, jrules)
        compile_library(work / "binaries" / "linux64" / f"{name}.so", name)
        sources = []
        for f in (WRAPPER, *ccore.SOURCES, *ccore.HEADERS):
            shutil.copy2(f, work / "sources" / f.name)
            sources.append(f.name)
        (work / "modelDescription.xml").write_bytes(_model_description(spec, name, rows, resolved, sources))
        with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zf:
            for f in sorted(work.rglob("*")):
                if f.is_file():
                    zf.write(f, f.relative_to(work).as_posix())
    complete_model_description(out, spec)
    return out
