"""Bad input found by fuzzing the readers and checks: 22 cases, each a clear ValueError or a correct acceptance.

Each case is one test: bad input gets a ValueError that names the problem and where it is;
input that is fine (float32 Ts, Unix timestamps, ``sep=";", decimal=","``, a UTF-8 BOM) is read.
"""

import warnings

import numpy as np
import pytest

import ehatools as eha
from ehatools import emulator
from ehatools._checks import DataError, integer, positive_ts
from ehatools.validation import resid

RNG = np.random.default_rng(0)
U = RNG.standard_normal(300)
Y = np.convolve(U, [0.0, 0.5, 0.3])[:300] + 0.01 * RNG.standard_normal(300)


def data(u=U, y=Y, Ts=0.05):
    return eha.IOData(u, y, Ts)


def write(tmp_path, text, name="d.csv", encoding="utf-8"):
    p = tmp_path / name
    p.write_bytes(text.encode(encoding))
    return p


# ------------------------------------------------------------------ accepted silently before
@pytest.mark.parametrize("Ts", [True, False, np.bool_(True), 1j, "0.05", None])
def test_ts_bool_complex_text_refused_everywhere(Ts):
    with pytest.raises(ValueError, match="Ts must be a finite number > 0"):
        data(Ts=Ts)
    with pytest.raises(ValueError, match="Ts must be a finite number > 0"):
        emulator.run_open_loop(eha.EHAParams(), np.zeros(3), Ts)
    with pytest.raises(ValueError, match="Ts must be a finite number > 0"):
        eha.PIDBank([[1, 0, 0]], Ts)


def test_complex_signal_refused_without_complex_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")                      # a ComplexWarning would fail here
        with pytest.raises(ValueError, match="column 'u': values must be real"):
            data(u=U + 1j)
        with pytest.raises(ValueError, match="column 'u': values must be real"):
            data(u=list(U[:-1]) + [1j])                   # a list holding one complex number


@pytest.mark.parametrize("value", [2.5, "3", True, None])
def test_non_integer_max_lag_refused(value):
    m = eha.arx(data(), 2, 2, 1)
    with pytest.raises(ValueError, match=f"max_lag must be a whole number, got {value!r}"):
        resid(m, data(), max_lag=value)
    assert resid(m, data(), max_lag=10.0).lags.size == 11      # a whole float is a whole number


@pytest.mark.parametrize("value", [2.5, "3", True])
def test_non_integer_max_neurons_refused(value):
    with pytest.raises(ValueError, match="max_neurons must be a whole number"):
        eha.RBFNetwork(max_neurons=value)


def test_data_scaled_by_1e200_is_refused_not_fitted_with_infinite_loss():
    with pytest.raises(ValueError, match=r"signal 'u' reaches \|3\.\d+e\+200\|: .*overflow.*rescale"):
        eha.arx(data(U * 1e200, Y * 1e200), 2, 2, 1)
    assert np.isfinite(eha.arx(data(U * 1e100, Y * 1e100), 2, 2, 1).loss)   # large but safe: fitted


def test_sweep_with_zero_amplitude_is_refused():
    plant = eha.paper.eq18_tf()
    with pytest.raises(ValueError, match=r"reference is zero at every sample \(amplitude = 0\?\)"):
        eha.sweep(plant, eha.paper.D, amplitude=0)
    with pytest.raises(ValueError, match="reference is zero"):
        eha.simulate_batch(plant, [[0.6, 0.05, 0.001]], reference=np.zeros(200))


def test_rbf_on_a_single_sample_refused():
    with pytest.raises(ValueError, match="at least 2 training samples"):
        eha.RBFNetwork().fit([[1.0, 2.0, 3.0]], [5.0])


def test_small_moving_mass_refused_up_front_by_rk4_naming_the_cause():
    p = eha.EHAParams(mass=0.05)
    need = int(np.ceil(0.05 * emulator.fastest_eigenvalue(p) / 2.0))
    assert need > emulator.MAX_SUBSTEPS
    with pytest.raises(ValueError, match=rf"too stiff.*needs {need} substeps.*mass = 0.05 kg"):
        emulator.run_open_loop(p, np.zeros(3), 0.05, method="rk4")
    with pytest.raises(ValueError, match="too stiff"):
        eha.run_closed_loop([0.6, 0.05, 0.001], params=p, duration=1.0, method="rk4")


# ------------------------------------------------------------------ unclear errors before
def test_latin1_csv_names_the_file_and_the_fix(tmp_path):
    p = write(tmp_path, "time [s],u [V],y [\u00b5m]\n0,1,1\n0.1,2,2\n0.2,1,3\n", "latin.csv", "latin-1")
    with pytest.raises(ValueError, match=r"latin\.csv: the file is not valid utf-8 text .*encoding='latin-1'"):
        eha.read_csv(p)
    d = eha.read_csv(p, encoding="latin-1")
    assert d.output_unit == "\u00b5m" and d.N == 3


def test_constant_output_is_blamed_on_the_output():
    with pytest.raises(ValueError, match=r"output 'y' is constant \(every sample = 0.0\)"):
        eha.arx(data(y=np.zeros(300)), 2, 2, 1)


@pytest.mark.parametrize("gains", [[[0.6 + 1j, 0.05, 0.001]], [["a", 0.05, 0.001]]])
def test_complex_or_text_gains_name_the_gains(gains):
    with pytest.raises(ValueError, match=r"gains \(Kp, Ki, Kd\): values (must be real|are not numeric)"):
        eha.PIDBank(gains, 0.05)
    with pytest.raises(ValueError, match=r"gains \(Kp, Ki, Kd\)"):
        eha.simulate_batch(eha.paper.eq18_tf(), gains)
    with pytest.raises(ValueError, match=r"gains \(Kp, Ki, Kd\)"):
        eha.run_closed_loop(gains, duration=1.0)
    with pytest.raises(ValueError, match="PID gain Kp must be a finite number"):
        eha.PID(gains[0][0], 0.05, 0.001, 0.05)


def test_identical_rbf_inputs_name_the_problem():
    X = np.ones((10, 3))
    with pytest.raises(ValueError, match="all 10 rows of X are the same input"):
        eha.RBFNetwork.scaled().fit(X, np.arange(10.0))


@pytest.mark.parametrize("grid", [[-1.0], [0.0, 1.0], [], [np.nan]])
def test_non_positive_spread_grid_refused(grid):
    with pytest.raises(ValueError, match="spread_grid must be a non-empty 1-D list of finite spreads > 0"):
        eha.RBFNetwork(spread="loo", spread_grid=grid)


# ------------------------------------------------------------------ wrongly refused before
def test_semicolon_and_decimal_comma(tmp_path):
    p = write(tmp_path, "time [s];u [V];y [cm]\n0,00;1,5;0,1\n0,05;2,5;0,2\n0,10;-1,0;0,3\n")
    d = eha.read_csv(p, sep=";", decimal=",")
    np.testing.assert_array_equal(d.u, [1.5, 2.5, -1.0])
    assert d.Ts == pytest.approx(0.05)
    with pytest.raises(ValueError, match=r"only one column was found with sep=',', but the lines contain ';': pass sep=';'"):
        eha.read_csv(p)
    with pytest.raises(ValueError, match=r"column 'u': row 0 is not numeric \('1,5'\); a decimal comma\? pass decimal=','"):
        eha.read_csv(p, sep=";")


def test_tab_separated_is_named(tmp_path):
    p = write(tmp_path, "time\tu\ty\n0\t1\t1\n0.1\t2\t2\n0.2\t1\t3\n")
    with pytest.raises(ValueError, match=r"pass sep='\\t'"):
        eha.read_csv(p)
    assert eha.read_csv(p, sep="\t").N == 3


def test_utf8_bom_before_metadata(tmp_path):
    p = write(tmp_path, "\ufeff# experiment: bom\ntime,u,y\n0,1,1\n0.1,2,2\n0.2,1,3\n")
    d = eha.read_csv(p)
    assert d.meta == {"experiment": "bom"} and d.N == 3


def test_unix_timestamps_at_1ms(tmp_path):
    t = 1.7e9 + 0.001 * np.arange(2000)
    lines = "\n".join(f"{ti:.3f},{u:.6f},{y:.6f}" for ti, u, y in zip(t, RNG.standard_normal(2000),
                                                                          RNG.standard_normal(2000)))
    d = eha.read_csv(write(tmp_path, "time [s],u [V],y [cm]\n" + lines + "\n"))
    assert d.Ts == pytest.approx(0.001, rel=1e-6) and d.t0 == pytest.approx(1.7e9)
    bad = t.copy()
    bad[1000:] += 0.0005                                                 # a real half-step gap is still found
    lines = "\n".join(f"{ti:.4f},1,{k}" for k, ti in enumerate(bad))
    with pytest.raises(ValueError, match="row 1000 has step"):
        eha.read_csv(write(tmp_path, "time,u,y\n" + lines + "\n", "gap.csv"))


def test_float32_ts_accepted_by_the_emulator():
    run = emulator.run_open_loop(eha.EHAParams(), np.zeros(4), np.float32(0.05))
    ref = emulator.run_open_loop(eha.EHAParams(), np.zeros(4), 0.05)
    np.testing.assert_array_equal(run.y, ref.y)
    assert positive_ts(np.float32(0.05)) == pytest.approx(0.05)


# ------------------------------------------------------------------ the shared checks themselves
def test_data_error_carries_row_and_column():
    with pytest.raises(DataError) as info:
        eha.IOData([1.0, np.nan, 2.0], [1.0, 2.0, 3.0], 0.1)
    assert (info.value.row, info.value.column) == (1, "u")
    assert isinstance(info.value, ValueError)


def test_integer_check():
    assert integer(3, "n") == 3 and integer(np.int64(4), "n") == 4 and integer(5.0, "n") == 5
    for bad in (True, 2.5, "3", None, np.nan):
        with pytest.raises(ValueError, match="n must be a whole number"):
            integer(bad, "n")
    with pytest.raises(ValueError, match="n must be >= 1"):
        integer(0, "n", minimum=1)


def test_complex_design_space_refused_without_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValueError, match="kp_spec: values must be real"):
            eha.DesignSpace(kp_spec=[0.5 + 1j], ki_spec=[0.05], kd_spec=[0.0])
    with pytest.raises(ValueError, match="ki_spec: value 1 is not finite"):
        eha.DesignSpace(kp_spec=[0.5], ki_spec=[0.05, np.inf], kd_spec=[0.0])


def test_non_integer_start_refused():
    with pytest.raises(ValueError, match="start must be a whole number, got 2.5"):
        eha.arx(data(), 2, 2, 1, start=2.5)


@pytest.mark.parametrize("value, message", [(2.5, "max_rounds must be a whole number"), (0, "max_rounds must be >= 1")])
def test_max_rounds_checked(value, message):
    with pytest.raises(ValueError, match=message):
        eha.tune(None, eha.paper.D, eha.paper.D_LARGE, evaluate=lambda g: {"cost": np.ones(len(g))}, max_rounds=value)


# ----------------------------------------------------------------------------- further bad-input cases

P18 = eha.paper.eq18_tf()


@pytest.mark.parametrize("call", [
    lambda: eha.loop_margins(P18, np.zeros((0, 3))),
    lambda: eha.evaluate_criteria(P18, np.zeros((0, 3))),
    lambda: eha.run_scenarios(np.zeros((0, 3)), [eha.EHAParams()], duration=1.0),
    lambda: eha.robust_sweep(np.zeros((0, 3)), [eha.EHAParams()], duration=1.0),
])
def test_no_gain_sets_is_named(call):
    with pytest.raises(ValueError, match=r"gains: no gain sets"):
        call()


def test_bad_executor_is_named():
    with pytest.raises(ValueError, match="executor must have a submit"):
        eha.run_scenarios([0.6, 0.05, 0.001], [eha.EHAParams()], duration=1.0, executor="x")


def test_empty_scenarios_are_named():
    with pytest.raises(ValueError, match="scenarios: an empty sequence"):
        eha.run_scenarios([0.6, 0.05, 0.001], [], duration=1.0)


@pytest.mark.parametrize("kw, match", [
    (dict(seed="x"), "seed must be a whole number"),
    (dict(noise="yes"), "noise must be True or False"),
    (dict(budget=12.5), "budget must be a whole number"),
    (dict(constraints={"total": np.inf}), "drop the constraint"),
    (dict(constraints={"total": "1.5"}), "bound must be a finite real number"),
])
def test_tune_adaptive_arguments(kw, match):
    args = {"budget": 10, **kw}
    with pytest.raises(ValueError, match=match):
        eha.tune_adaptive(lambda g: {"cost": g.sum(axis=1), "total": g.sum(axis=1)},
                          [[0, 1], [0, 1], [0, 1]], **args)


def test_sample_scenarios_seed_and_model():
    with pytest.raises(ValueError, match="seed must be a whole number"):
        eha.uncertainty.sample_scenarios(4, seed="x")
    with pytest.raises(ValueError, match="model must be an UncertaintyModel"):
        eha.uncertainty.sample_scenarios(4, model={"mass": (10, 20)})


def test_load_record_columns_must_be_a_mapping(tmp_path):
    p = tmp_path / "rec.csv"
    p.write_text("t,u,y\n0,0,0\n0.05,1,0.1\n0.1,1,0.2\n")
    with pytest.raises(ValueError, match="columns must be a dict"):
        eha.load_record(p, columns=[0, 1, 2])


def test_compare_closed_loop_arguments():
    import os

    data = eha.read_csv(os.path.join(os.path.dirname(__file__), "..", "data", "eha_multisine.csv"))[:400]
    idn = eha.arx(data, 2, 2, 1)
    with pytest.raises(ValueError, match="data must be an IOData"):
        eha.compare_closed_loop(idn, np.zeros(5), eha.PID(1.0, 0.1, 0.0, data.Ts))
    with pytest.raises(ValueError, match="command_tolerance"):
        eha.compare_closed_loop(idn, data, eha.PID(1.0, 0.1, 0.0, data.Ts), command_tolerance=np.nan)


def test_evaluate_criteria_takes_one_name():
    c = eha.evaluate_criteria(P18, [[0.968, 0.04, 0.0091]], which="Ms")
    assert list(c.values) == ["Ms"]


@pytest.mark.parametrize("bad, match", [
    (np.inf, "drop the constraint"), (True, "finite real number"), ("1.6", "finite real number"),
    (np.nan, "Ms.*NaN"),
])
def test_one_constraint_rule_everywhere(bad, match):
    """tune, evaluator, Criteria.feasible, tune_adaptive and robust share one bound rule."""
    with pytest.raises(ValueError, match=match):
        eha.tune(P18, eha.paper.D, eha.paper.D_LARGE, constraints={"Ms": bad})
    with pytest.raises(ValueError, match=match):
        eha.evaluator(P18, constraints={"Ms": bad})
    c = eha.evaluate_criteria(P18, [[0.968, 0.04, 0.0091]], which=["Ms"])
    with pytest.raises(ValueError, match=match):
        c.feasible({"Ms": bad})
    with pytest.raises(ValueError, match=match):
        eha.robust_evaluator([eha.EHAParams()], constraints={"Ms": bad})
    with pytest.raises(ValueError, match=match):
        eha.tune_adaptive(lambda g: {"cost": g.sum(axis=1), "Ms": g.sum(axis=1)}, [[0, 1]] * 3,
                          constraints={"Ms": bad})


def test_float32_bound_accepted_everywhere():
    b = np.float32(1.6)
    assert eha.evaluator(P18, constraints={"Ms": b}).constraints == {"Ms": float(b)}
    assert eha.robust_evaluator([eha.EHAParams()], constraints={"Ms": b}).constraints == {"Ms": float(b)}
