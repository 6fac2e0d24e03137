"""The calibration tool on synthetic data: parameters that generated the
data are recovered within their reported confidence intervals; bad input is
refused by name."""
import numpy as np
import pytest

from reducer_fmu import reducers
from reducer_fmu.analysis.calibrate import Bench, Condition, calibrate, predict, read_conditions, split

BENCH = Bench("compact", "te", stat="rms", duration=0.2, transient=0.05)
SPEEDS, LOADS = (300.0, 1000.0, 2000.0, 3000.0), (10.0, 20.0)


def test_parameters_that_made_the_data_are_recovered_within_their_confidence_intervals():
    """Measured TE RMS of the compact reducer at 4 speeds x 2 loads, made by
    the model itself with te1_amp and te2_amp at 1.5 and 0.7 times their
    presets, with 1 % of pseudo-random noise: fitted from the presets, each
    true value lies inside its 95 % interval, the intervals are tight (below
    15 % of the value) and the residuals are of the noise's size."""
    preset = {p.name: p.default for p in reducers.get("compact").params}
    truth = {"te1_amp": 1.5 * preset["te1_amp"], "te2_amp": 0.7 * preset["te2_amp"]}
    rng = np.random.default_rng(7)
    conds = []
    for s in SPEEDS:
        for ld in LOADS:
            y = predict(BENCH, truth, Condition(s, ld, 1.0))
            conds.append(Condition(s, ld, y * (1.0 + 0.01 * rng.standard_normal())))
    fit = calibrate(BENCH, list(truth), conds, scheduler="serial", progress=False)
    for name, v, (lo, hi) in zip(fit.names, fit.values, fit.ci95):
        assert lo <= truth[name] <= hi, (name, v, lo, hi, truth[name])
        assert (hi - lo) / 2 < 0.15 * v
    rms = np.sqrt(np.mean([r["rel_error"] ** 2 for r in fit.fitted_on]))
    assert rms < 0.03
    assert fit.rough == []       # the compact's TE RMS is smooth in its TE amplitudes


def test_holdout_split_and_bad_input(tmp_path):
    f = tmp_path / "d.csv"
    f.write_text("# a comment\nload_Nm,speed_rpm,pp\n0,500,0.1\n30,500,0.2\n0,1000,0.3\n30,1000,0.4\n")
    conds = read_conditions(f, "pp")
    fit_set, held = split(conds, "speed_rpm=1000")
    assert [c.speed_rpm for c in fit_set] == [500.0, 500.0] and [c.measured for c in held] == [0.3, 0.4]
    with pytest.raises(ValueError, match="missing column"):
        read_conditions(f, "accel")
    with pytest.raises(ValueError, match="holdout"):
        split(conds, "rpm=1000")
    with pytest.raises(ValueError, match="no parameter 'nope'"):
        calibrate(BENCH, ["nope"], conds, scheduler="serial", progress=False)
    with pytest.raises(ValueError, match="more conditions than parameters"):
        calibrate(BENCH, ["te1_amp", "te2_amp"], conds[:2], scheduler="serial", progress=False)
    with pytest.raises(ValueError, match="stat"):
        Bench("compact", "te", stat="max")


def test_a_parameter_the_data_push_out_of_range_is_reported_at_its_bound():
    """Data three times what the largest allowed te1_amp gives: the fit ends
    on the bound and says so."""
    table = {p.name: p for p in reducers.get("compact").params}
    top = {"te1_amp": table["te1_amp"].hi}
    conds = [Condition(s, 20.0, 3.0 * predict(BENCH, top, Condition(s, 20.0, 1.0))) for s in (1000.0, 3000.0)]
    fit = calibrate(BENCH, ["te1_amp"], conds, scheduler="serial", progress=False)
    assert fit.at_bound == ["te1_amp"]
    assert fit.values[0] == pytest.approx(table["te1_amp"].hi, rel=1e-6)


def test_parameters_at_load_take_each_conditions_load(monkeypatch):
    """Bench.at_load: the named parameters are set to each condition's load
    [N m], 1 N m at no load (e.g. mg_torque_ref, the tooth contact at the
    operating torque), on top of the held and fitted values (here the
    compact's J_load stands in: any parameter whose range takes the load)."""
    import reducer_fmu.analysis.calibrate as calibrate_mod
    from reducer_fmu.analysis.calibrate import Condition, series
    seen = []
    real = calibrate_mod.engine_bench

    def spy(spec, speed, load, values=None, **kw):
        seen.append(dict(values))
        return real(spec, speed, load, values, **kw)

    monkeypatch.setattr(calibrate_mod, "engine_bench", spy)
    b = Bench("compact", "te", duration=0.002, transient=0.0, dt=1e-4, values=(("te_scale", 0.5),),
              at_load=("J_load",))
    for load, want in ((30.0, 30.0), (0.0, 1.0)):
        xs = series(b, {"te_scale": 0.7}, Condition(1000.0, load, 1.0))
        assert len(xs["te"]) == 20
        assert seen[-1] == {"te_scale": 0.7, "J_load": want}


def test_fit_bounds_must_lie_inside_the_parameters_range():
    """An open-ended parameter (J_load) needs --bounds; bounds outside the
    range or for a parameter not fitted are refused by name."""
    conds = [Condition(1000.0, 30.0, 1e-5 * (k + 1)) for k in range(3)]
    with pytest.raises(ValueError, match="--bounds J_load=LO,HI"):
        calibrate(BENCH, ["J_load"], conds, scheduler="serial", progress=False)
    with pytest.raises(ValueError, match="--bounds J_load=-1,1"):
        calibrate(BENCH, ["J_load"], conds, bounds={"J_load": (-1.0, 1.0)}, scheduler="serial",
                  progress=False)
    with pytest.raises(ValueError, match="not among the fitted"):
        calibrate(BENCH, ["te1_amp"], conds, bounds={"J_load": (0.01, 1.0)}, scheduler="serial",
                  progress=False)


def test_start_values_must_lie_inside_the_fit_range():
    """A starting value outside its fit range is refused by name, not clamped."""
    conds = [Condition(1000.0, 30.0, 1e-5 * (k + 1)) for k in range(3)]
    with pytest.raises(ValueError, match=r"--start te1_amp=-1: outside the fit range \[0, "):
        calibrate(BENCH, ["te1_amp"], conds, start=[-1.0], scheduler="serial", progress=False)
    with pytest.raises(ValueError, match="1 values for 2 fitted"):
        calibrate(BENCH, ["te1_amp", "te2_amp"], conds, start=[1e-6], scheduler="serial", progress=False)
    with pytest.raises(ValueError, match=r"--start te2_amp: not among the fitted parameters \(te1_amp\)"):
        calibrate(BENCH, ["te1_amp"], conds, start={"te2_amp": 1e-6}, scheduler="serial", progress=False)
    with pytest.raises(ValueError, match=r"--start te2_amp=-1: outside the fit range"):   # te1_amp from its preset
        calibrate(BENCH, ["te1_amp", "te2_amp"], conds, start={"te2_amp": -1.0}, scheduler="serial",
                  progress=False)


def test_a_condition_whose_prediction_jumps_is_flagged_rough(monkeypatch, tmp_path):
    """A condition whose prediction jumps under a tiny parameter change (here
    a toy with a fast sine in the parameter, as a rattling mesh's peak-to-peak
    behaves) is flagged rough at the solution; smooth ones, linear and
    quadratic in the parameter, are not, though the quadratic is far from
    linear over the step: its second difference is exactly 2 d^2 with d the
    step, ROUGH_STEP times the start value (the parameter's scale)."""
    import reducer_fmu.analysis.calibrate as cal

    def toy(bench, fitted, c):
        a = fitted["te1_amp"] / 1e-6
        if c.speed_rpm == 3000.0:
            return a * (1.0 + 0.3 * np.sin(1e5 * a))
        return a * c.speed_rpm / 1000.0 + (a * a if c.speed_rpm == 2000.0 else 0.0)

    monkeypatch.setattr(cal, "predict", toy)
    truth = {"te1_amp": 1.3e-6}
    conds = [Condition(s, 20.0, toy(None, truth, Condition(s, 20.0, 1.0))) for s in (300.0, 1000.0, 2000.0)]
    held = [Condition(3000.0, 20.0, 3.9)]
    fit = cal.calibrate(BENCH, ["te1_amp"], conds, held_out=held, start=[1e-6], bounds={"te1_amp": (0, 1e-5)},
                        scheduler="serial", progress=False)
    assert fit.values[0] == pytest.approx(1.3e-6, rel=1e-6)
    assert [(r["speed_rpm"], r["load_Nm"]) for r in fit.rough] == [(3000.0, 20.0)]
    lin1, lin2, quad = [r["roughness"] for r in fit.fitted_on]
    assert lin1 < 1e-12 and lin2 < 1e-12
    assert quad == pytest.approx(2 * cal.ROUGH_STEP ** 2 / conds[2].measured, rel=1e-3)
    assert fit.to_dict()["rough"] == [{"speed_rpm": 3000.0, "load_Nm": 20.0}]
    from reducer_fmu.analysis.plots import calibration_plot
    assert all(f.stat().st_size > 0 for f in calibration_plot(fit, tmp_path, title="toy"))


def test_the_channel_bandwidth_is_recovered_with_a_model_parameter():
    """The sensor bandwidth of the bench channel (a paper seldom gives it) is
    fitted like a model parameter: TE RMS of the compact reducer seen through
    a 400 Hz low-pass (its 14.4th-order TE line runs from 72 Hz at 300 rpm to
    720 Hz at 3000 rpm), te2_amp at 1.3 times its preset, 1 % noise; fitted
    from 800 Hz and the preset, both true values lie inside their 95 %
    intervals."""
    preset = {p.name: p.default for p in reducers.get("compact").params}
    truth = {"te2_amp": 1.3 * preset["te2_amp"], "bandwidth": 400.0}
    rng = np.random.default_rng(7)
    conds = [Condition(s, ld, predict(BENCH, truth, Condition(s, ld, 1.0)) * (1.0 + 0.01 * rng.standard_normal()))
             for s in SPEEDS for ld in LOADS]
    fit = calibrate(BENCH, list(truth), conds, start=[preset["te2_amp"], 800.0], scheduler="serial",
                    progress=False)
    for name, v, (lo, hi) in zip(fit.names, fit.values, fit.ci95):
        assert lo <= truth[name] <= hi, (name, v, lo, hi, truth[name])
        assert (hi - lo) / 2 < 0.15 * v
    assert fit.bench["bandwidth"] == fit.values[1]      # the bench the fitted values describe


def test_a_fitted_bandwidth_needs_a_start_and_a_range_below_nyquist():
    """--fit bandwidth without a start (none given, no --bandwidth) and bounds
    reaching the 1e-4 s step's 5 kHz Nyquist frequency are refused by name."""
    conds = [Condition(1000.0, 30.0, 1e-5 * (k + 1)) for k in range(3)]
    with pytest.raises(ValueError, match="--fit bandwidth: needs a start value"):
        calibrate(BENCH, ["bandwidth"], conds, scheduler="serial", progress=False)
    with pytest.raises(ValueError, match=r"--bounds bandwidth=100,5000: must satisfy 0 < lo < hi < 5000 Hz"):
        calibrate(BENCH, ["bandwidth"], conds, start=[1000.0], bounds={"bandwidth": (100.0, 5000.0)},
                  scheduler="serial", progress=False)
    with pytest.raises(ValueError, match=r"--start bandwidth=10: outside the fit range \[50, 4950\]"):
        calibrate(BENCH, ["bandwidth"], conds, start=[10.0], scheduler="serial", progress=False)


def test_speed_exponents_are_the_power_laws_of_the_rows():
    """Rows that follow measured = 2 n^1.2 and predicted = 3 n^2 (n the speed)
    give exponents 1.2 and 2 exactly at each load, overall and between
    consecutive speeds; a load with one speed, or
    with a value that is not positive, has none."""
    from reducer_fmu.analysis.calibrate import speed_exponents
    rows = [{"speed_rpm": n, "load_Nm": ld, "measured": 2 * n ** 1.2 * (1 + ld), "predicted": 3 * n ** 2}
            for n in (500.0, 1000.0, 1500.0, 2000.0) for ld in (30.0, 50.0)]
    rows += [{"speed_rpm": 500.0, "load_Nm": 80.0, "measured": 1.0, "predicted": 1.0}]
    rows += [{"speed_rpm": n, "load_Nm": 100.0, "measured": 1.0, "predicted": p} for n, p in ((500.0, 1.0),
                                                                                               (1000.0, 0.0))]
    got = speed_exponents(rows)
    assert [(q["load_Nm"], q["speeds"]) for q in got] == [(30.0, 4), (50.0, 4)]
    for q in got:
        assert q["measured"] == pytest.approx(1.2, rel=1e-12) and q["predicted"] == pytest.approx(2.0, rel=1e-12)
        assert q["local_measured"] == pytest.approx([1.2] * 3, rel=1e-12)
        assert q["local_predicted"] == pytest.approx([2.0] * 3, rel=1e-12)
    kinked = [{"speed_rpm": n, "load_Nm": 0.0, "measured": v, "predicted": v}
              for n, v in ((500.0, 1.0), (1000.0, 2.0), (1500.0, 2.0), (2000.0, 4.0))]
    q, = speed_exponents(kinked)
    assert q["local_measured"] == pytest.approx([1.0, 0.0, np.log(2) / np.log(4 / 3)], abs=1e-12)


def test_the_calibrate_command_prints_fit_held_out_errors_and_growth(tmp_path, capsys):
    """`reducer-fmu calibrate` end to end on data the compact makes itself
    (te1_amp at 1.5 x its preset, TE RMS): the JSON holds the recovered value
    within its interval, the held-out rows and the growth exponents (the
    measured and predicted ones equal, the data being the model's); the text
    prints the held-out mean and a growth line per load; a fitted bandwidth
    without a start is refused by name with exit code 2."""
    import json

    from reducer_fmu.cli import main
    preset = {p.name: p.default for p in reducers.get("compact").params}
    truth = {"te1_amp": 1.5 * preset["te1_amp"]}
    rows = ["speed_rpm,load_Nm,te_rms"]
    for s in (300.0, 1000.0, 3000.0):
        for ld in LOADS:
            rows.append(f"{s},{ld},{predict(BENCH, truth, Condition(s, ld, 1.0))!r}")
    data = tmp_path / "te.csv"
    data.write_text("\n".join(rows) + "\n")
    base = ["calibrate", "compact", "--data", str(data), "--column", "te_rms", "--quantity", "te", "--stat", "rms",
            "--duration", "0.2", "--transient", "0.05", "--holdout", "speed_rpm=1000", "--scheduler", "serial"]
    assert main(base + ["--fit", "te1_amp", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    (lo, hi), = d["ci95"]
    assert lo <= truth["te1_amp"] <= hi and d["values"][0] == pytest.approx(truth["te1_amp"], rel=1e-4)
    assert [r["speed_rpm"] for r in d["held_out"]] == [1000.0, 1000.0]
    assert d["held_out_mean_abs_rel_error"] < 1e-4
    assert [q["load_Nm"] for q in d["speed_exponents"]] == list(LOADS)
    for q in d["speed_exponents"]:
        assert q["predicted"] == pytest.approx(q["measured"], abs=1e-3)
    assert main(base + ["--fit", "te1_amp"]) == 0
    out = capsys.readouterr().out
    assert "held-out mean |error|" in out and out.count("measured n = ") == len(LOADS)
    assert main(base + ["--fit", "te1_amp", "bandwidth"]) == 2
    assert "--fit bandwidth: needs a start value" in capsys.readouterr().err
