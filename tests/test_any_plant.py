"""The design on any plant (issue 28): spaces proposed from the identified plant on a user's record,
the record's command limits and references, and the tuners' messages on plants they cannot tune."""

import control as ct
import numpy as np
import pytest

import ehatools as eha
from ehatools import paper
from ehatools.baselines import WIDE_BOX
from ehatools.plan import PAPER_REFERENCES, design_plan, record_references

STAGE_TS = 1e-3            # [s] 1 kHz
STAGE_GAIN = 0.01          # [m/(V s)] integrating gain of the stage
STAGE_LAG = 0.002          # [s] its lag
STAGE_KP = 39000.0         # [V/m] the loop gain the real stage ran
STAGE_LIMITS = (-10.0, 10.0)   # [V]


def stage_plant(Ts=STAGE_TS, gain=STAGE_GAIN, lag=STAGE_LAG):
    """A positioning stage, integrator + lag, V -> m, zero-order hold at Ts [s]."""
    return ct.c2d(ct.tf([gain], [lag, 1.0, 0.0]), Ts, "zoh")


def stage_record(path, plant=None, kp=STAGE_KP, seconds=4.0, span=0.18, noise=1e-6, seed=0):
    """A closed-loop record of ``plant`` under a P loop of gain ``kp`` [V/m], saturated at STAGE_LIMITS.

    The reference is a multisine (0.05, 0.21 and 0.83 Hz) of peak-to-peak ``span`` [m], slow enough
    for the command to stay mostly inside the limits; the position carries white noise of ``noise``
    [m].  Written as a CSV with units in the header (time [s], u [V], y [m], r [m]).
    """
    plant = stage_plant() if plant is None else plant
    rng = np.random.default_rng(seed)
    Ts = plant.dt
    n = int(round(seconds / Ts))
    t = np.arange(n) * Ts
    r = sum(a * np.sin(2 * np.pi * f * t + ph) for a, f, ph in ((0.8, 0.05, 0.0), (0.1, 0.21, 1.0), (0.02, 0.83, 2.0)))
    r = (r - r[0]) * span / (r.max() - r.min())        # from rest at the stage's zero
    num, den = (np.atleast_1d(np.squeeze(v)) for v in ct.tfdata(plant))
    num = np.r_[np.zeros(len(den) - len(num)), num]
    y = np.zeros(n)
    u = np.zeros(n)
    for k in range(n):
        y[k] = sum(num[i] * u[k - i] - den[i] * y[k - i] for i in range(1, len(den)) if k - i >= 0) / den[0]
        u[k] = np.clip(kp * (r[k] - y[k] - noise * rng.standard_normal()), *STAGE_LIMITS)
    ym = y + noise * rng.standard_normal(n)
    np.savetxt(path, np.column_stack([t, u, ym, r]), delimiter=",", header="time [s],u [V],y [m],r [m]",
               comments="", fmt="%.9g")
    return path


def _setup(path, **kw):
    return eha.notebook.notebook_setup(path, {"reference": "r"}, orders=(2, 2, 1), controller={"Kp": STAGE_KP}, **kw)


def test_steps_1_7_on_a_stage_in_metres_near_the_brute_force(tmp_path):
    # the target of issue 28: a record in m at 1 kHz, Steps 1-7 in the space proposed from the identified
    # model, with the record's command limits; the brute force a log grid over four decades per gain
    setup = _setup(stage_record(tmp_path / "stage.csv"))
    plan = setup.design(STAGE_LIMITS)
    assert plan.source == "proposed" and plan.proposal.kind == "integrating" and plan.u_limits == STAGE_LIMITS
    assert plan.references["step"]["amplitude"] == pytest.approx(0.018, rel=1e-6)     # 10 % of 0.18 m
    kw = dict(reference="step", duration=0.3, **plan.sim_kw("step"))
    res = eha.tune(setup.model, plan.space, plan.large_space, max_rounds=2, **kw)
    assert eha.loop_margins(setup.model, [res.gains]).stable[0]
    axes = [np.geomspace(c / 100, c * 100, 7) for c in plan.proposal.centre]
    grid = np.array(np.meshgrid(*axes, indexing="ij")).reshape(3, -1).T
    best = np.min(eha.sweep(setup.model, grid, step_info=False, **kw)["step_ise"])
    assert res.cost <= 1.5 * best
    # the paper's Table 1 per cm, converted to V/m, is a labelled reference only
    converted = plan.paper_space(paper.D)
    assert converted.kp[0] == pytest.approx(paper.D.kp[0] * 100) and "the paper's, per m" in converted.name


def test_design_plan_on_the_shipped_record_is_the_papers():
    model = eha.identify(eha.load_record(paper_csv()), (3, 3, 1), (1, 1001)).model
    plan = design_plan(model, True)
    assert plan.space is paper.D and plan.large_space is paper.D_LARGE and plan.u_limits is None
    assert plan.references == PAPER_REFERENCES and plan.criteria_kw() == {} and plan.sim_kw("step") == {"amplitude": 1.0}
    assert plan.box.tolist() == WIDE_BOX.tolist()
    assert plan.start.tolist() == list(paper.TABLE2["sine"])


def paper_csv():
    from ehatools.record import SHIPPED_RECORD
    return SHIPPED_RECORD


def test_record_references_and_their_checks(tmp_path, capsys):
    data = eha.load_record(stage_record(tmp_path / "stage.csv", seconds=1.0), {"reference": "r"})
    span = np.ptp(data.extra["r"])
    refs = record_references(data, "r")
    assert refs["step"]["amplitude"] == pytest.approx(0.1 * span) and refs["sine"]["amplitude"] == pytest.approx(0.1 * span)
    assert record_references(data)["step"]["amplitude"] == pytest.approx(0.1 * np.ptp(data.y))   # no reference column
    assert record_references(data, "r", stroke=0.01)["step"]["amplitude"] == pytest.approx(0.005)  # half the stroke
    assert eha.check_references(refs, data, "r", stroke=0.25) == ()
    # the paper's 1-unit step is a 1 m step here: beyond the record's range and the stroke
    out = "\n".join(eha.check_references(PAPER_REFERENCES, data, "r", stroke=0.25))
    assert "the step reference moves 1 m, beyond the record's reference range" in out
    assert "beyond the stroke of 0.25 m" in out
    assert capsys.readouterr().out == ""                          # the library reports; a notebook prints
    # REFERENCES given by the user are taken as given
    plan = design_plan(stage_plant(), False, data, ("m", "V"), references={"step": {"amplitude": 0.01},
                                                                   "sine": {"amplitude": 0.01, "frequency": 1.0}},
                       reference="r")
    assert plan.references["sine"] == {"amplitude": 0.01, "frequency": 1.0}


def test_evaluate_criteria_simulates_the_command_limits():
    G = paper.eq18_tf()
    g = np.array([[2.0, 0.0, 0.01], [1.0, 0.1, 0.01]])
    free = eha.evaluate_criteria(G, g, ("step_ise", "peak_u"), step_amplitude=5.0)
    lim = eha.evaluate_criteria(G, g, ("step_ise", "peak_u"), step_amplitude=5.0, u_limits=(-2.0, 2.0))
    ref = eha.sweep(G, g, "step", amplitude=5.0, u_limits=(-2.0, 2.0))
    assert lim["step_ise"] == pytest.approx(ref["step_ise"], rel=1e-12)
    assert np.all(lim["peak_u"] <= 2.0 + 1e-12) and free["peak_u"][0] > 2.0
    assert lim["step_ise"][0] > free["step_ise"][0] * 1.01
    assert lim.settings["u_limits"] == (-2.0, 2.0)


def test_tune_names_the_criterion_where_no_gain_set_is_stable():
    space = eha.DesignSpace(kp_spec=[500.0, 600.0], ki_spec=[0.0], kd_spec=[0.0, 1.0], name="")
    with pytest.raises(ValueError, match=r"only 0 of the 4 gain sets of the space have a finite 'step_ise' "
                                         r"\(4 unstable or failed\)"):
        eha.tune(paper.eq18_tf(), space, space, refine=False)


def test_tune_evaluate_contract_message():
    space = eha.DesignSpace(kp_spec=[0.5, 0.6], ki_spec=[0.0], kd_spec=[0.0])
    with pytest.raises(ValueError, match=r"a mapping with the key 'cost', got list"):
        eha.tune(evaluate=lambda g: [1.0] * len(g), space=space, large_space=space, refine=False)


def test_baselines_on_self_regulating_and_unstable_plants():
    Ts = 0.05
    a = np.exp(-Ts / 0.5)
    G = ct.tf([2.0 * (1 - a)], [1, -a, 0], Ts)                      # a lag, self-regulating
    p = eha.propose_space(G)
    opt = eha.constrained_optimum(G, [[0.01, 2.0], [0.0, 5.0], [0.0, 0.1]], shape=(3, 3, 3), polish=False)
    base = eha.classical_baselines(G, optimum=opt, spaces=(p.space, p.large_space), tune_kw=dict(refine=False, duration=2.0))
    assert base["SIMC"] == pytest.approx(p.centre) and "Steps 1-7 (proposed)" in base
    assert eha.loop_margins(G, [base["Steps 1-7 (proposed)"]]).stable[0]
    U = ct.tf([0.05], [1, -1.1, 0], Ts)                             # open-loop unstable
    with pytest.warns(UserWarning, match=r"SIMC left out: .*pole at z = 1.1"):
        eha.classical_baselines(U, optimum=opt, spaces=(p.space, p.large_space), tune_kw=dict(refine=False, duration=2.0))


def test_engineering_notation_and_blank_missing():
    import warnings

    import pandas as pd
    # notebook 01 printed a record in metres' validation losses (1e-12 m²) as 0.0
    assert eha.engineering(2.88412e-12, "m²") == "2.884e-12 m²"
    assert eha.engineering(3.54219e-05) == "35.42e-06" and eha.engineering(999.96) == "1.000e+03"
    assert eha.engineering(12.3456, "V") == "12.35 V" and eha.engineering(0.0) == "0"
    # notebooks 01 and 03 blanked missing cells with fillna(""): a Pandas4Warning on pandas 3
    frame = pd.DataFrame({"a": [1.0, np.nan], "b": [1, 2]})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        shown = eha.blank_missing(frame)
    assert shown["a"].tolist() == [1.0, ""] and shown["b"].tolist() == [1, 2] and frame["a"].isna()[1]
    assert eha.blank_missing(frame.fillna(0.0)).dtypes.tolist() == [np.float64, np.int64]


def test_criteria_frame_in_the_notebooks_unit_labels():
    # notebook 06 on a headerless record without POSITION_UNIT: KeyError 'step ISE [position unit² s]',
    # its labels say "position unit" where the model's table said cm
    u = np.random.default_rng(1).standard_normal(400)
    data = eha.IOData(u, np.cumsum(np.r_[0.0, u[:-1]]) * 0.01 + 1e-3 * np.sin(np.arange(400)), 0.05)
    model = eha.identify(data, (2, 2, 1)).model
    pos_unit, cmd_unit = eha.unit_labels(data)
    crit = eha.evaluate_criteria(model, [[1.0, 0.0, 0.0]], ("step_ise", "Ms"))
    frame = crit.to_frame(labels=True, command_unit=cmd_unit, position_unit=pos_unit)
    assert f"step ISE [{pos_unit}² s]" in frame.columns and pos_unit == "position unit"


def test_the_experiment_and_the_step_test_of_notebook_07_agree(tmp_path):
    # notebook 07 printed an observed ISE of 0.043 beside a regret of +1276 % against J* = 0.590: its
    # experiments ran the model without the command limits, its step test with them
    setup = _setup(stage_record(tmp_path / "stage.csv"))
    plan = setup.design(STAGE_LIMITS)
    g = np.array([[3e4, 0.0, 20.0], [1e4, 1e5, 5.0]])
    experiment = eha.evaluator(setup.model, "step_ise", {"overshoot": 5.0}, duration=0.3, **plan.criteria_kw())
    test = eha.simulate_batch(setup.model, g, reference="step", duration=0.3, u_limits=STAGE_LIMITS,
                              **plan.references["step"])
    assert experiment(g)["cost"] == pytest.approx(test.ise, rel=1e-9)


def test_design_plan_of_an_open_loop_unstable_plant():
    U = ct.tf([0.05], [1, -1.1, 0], 0.05)
    data = eha.IOData(np.r_[np.zeros(10), np.ones(90)], np.linspace(0.0, 2.0, 100), 0.05, output_unit="mm",
                      input_unit="V")
    with pytest.raises(ValueError, match=r"open-loop unstable \(pole at z = 1.1"):
        design_plan(U, False, data, ("mm", "V"))
    plan = design_plan(U, False, data, ("mm", "V"), controller={"Kp": 12.0, "Kd": 0.5})
    assert plan.proposal.kind == "unstable" and plan.start.tolist() == [12.0, 0.0, 0.5]
    assert plan.box[0].tolist() == pytest.approx([0.24, 24.0])


def test_the_proposal_is_slowed_where_the_tight_centre_has_no_gain_margin():
    # MotorRotation's model (no units) has almost no effective delay: notebook 03's tight SIMC space left
    # 1535 of its 1560 gain sets unstable; the plan doubles tau_c until the centre has a gain margin of 2
    from ehatools.record import SHIPPED_RECORD
    setup = eha.notebook.notebook_setup(SHIPPED_RECORD.parent / "MotorRotation.csv", {"time": 0, "input": 1, "output": 2},
                               orders=(2, 2, 1), estimation=(1, 7600), offset="estimate")
    plan = setup.design()
    assert plan.proposal.tau_c > 2 * plan.proposal.theta and "slowed from the tight" in plan.notes[0]
    assert eha.loop_margins(setup.model, [plan.proposal.centre]).gain_margin[0] >= 2.0
    assert eha.sweep(setup.model, plan.large_space, **plan.sim_kw("step")).stable.all()


def test_saturated_batch_takes_the_linear_path_only_where_nothing_saturates():
    G = paper.eq18_tf()
    g = np.array([[0.5, 0.05, 0.001], [3.0, 0.5, 0.05], [0.9, 0.0, 0.0], [40.0, 0.0, 0.0]])   # the last unstable
    for ref in ("step", "sine", "load"):
        size = dict(load_voltage=4.0) if ref == "load" else dict(amplitude=4.0)
        auto = eha.simulate_batch(G, g, ref, u_limits=(-2.5, 2.5), **size)
        loop = eha.simulate_batch(G, g, ref, u_limits=(-2.5, 2.5), method="loop", **size)
        assert auto.stable.tolist() == loop.stable.tolist()
        ok = auto.stable
        assert auto.ise[ok] == pytest.approx(loop.ise[ok], rel=1e-9)
        assert np.nanmax(np.abs(auto.u - loop.u)) < 1e-9


def test_a_held_set_point_and_a_pole_just_outside_z1():
    """A step logged from its first sample (the set point is constant over the record) sizes the references
    from the positions' span; on a plant with a real pole just outside z = 1 (a conditionally stable P loop)
    slowing the SIMC centre is stopped before it turns the stable centre unstable."""
    import control as ct

    from ehatools.plan import _robust_proposal

    t = np.arange(301) * 1e-3
    y = 100.0 * (1 - np.exp(-t / 0.05))
    data = eha.IOData(np.ones_like(t), y, 1e-3, output_unit="mm", extra={"r": np.full_like(t, 100.0)})
    refs = eha.record_references(data, "r")
    assert refs["step"]["amplitude"] == pytest.approx(0.1 * (y.max() - y.min()))
    assert eha.check_references(refs, data, "r") == ()
    plant = ct.tf([0.0007864, 0.001971], [1, -1.896, 0.8958], 1e-3)      # poles 1.0019 and 0.894
    proposal = _robust_proposal(plant, None)
    assert eha.loop_margins(plant, [proposal.centre]).stable[0]
