"""Progress bars: shown on request, silent in tests and with progress=False, bad settings refused."""

import numpy as np
import pytest

import ehatools as eha
from ehatools.progress import ENV_VAR, progress_bar, progress_enabled

GAINS = np.array([[0.6, 0.05, 0.001], [0.8, 0.06, 0.005]])


def test_default_is_silent_under_pytest_and_with_the_environment_switch(monkeypatch):
    assert progress_enabled(None) is False                  # PYTEST_CURRENT_TEST is set
    monkeypatch.delenv("PYTEST_CURRENT_TEST")
    monkeypatch.setenv(ENV_VAR, "0")
    assert progress_enabled(None) is False
    assert progress_enabled(True) is True and progress_enabled(False) is False


def test_bad_progress_setting_is_refused():
    with pytest.raises(ValueError, match="progress must be True, False or None, got 'yes'"):
        progress_enabled("yes")


def test_scenario_batch_draws_a_bar_on_request_and_none_without(capsys):
    scen = [eha.EHAParams(), eha.EHAParams(mass=12.0)]
    shown = eha.run_scenarios(GAINS, scen, duration=1.0, progress=True, chunk_size=1)
    err = capsys.readouterr().err
    assert "2 scenarios x 2 gain sets" in err and "/4 [" in err
    quiet = eha.run_scenarios(GAINS, scen, duration=1.0, progress=False, chunk_size=1)
    assert capsys.readouterr().err == ""
    np.testing.assert_array_equal(shown.ise, quiet.ise)     # the bar does not change the result


def test_tune_adaptive_counts_its_experiments(capsys):
    from ehatools.baselines import WIDE_BOX
    ev = eha.evaluator(eha.paper.eq18_tf(), cost="step_ise", constraints={"overshoot": 5.0})
    eha.tune_adaptive(ev, WIDE_BOX, budget=10, constraints={"overshoot": 5.0}, progress=True)
    assert "tune_adaptive" in capsys.readouterr().err


def test_silent_bar_has_the_interface():
    with progress_bar(3, "x", progress=False) as bar:
        bar.update(2)
        bar.set_postfix_str("ok")
