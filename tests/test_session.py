"""The persistent session log of tune_adaptive: kill and resume, torn lines, failed experiments,
the safety gate, and bad input (the log is never truncated or rewritten)."""

import json
import multiprocessing as mp
import os
import shutil
import time

import control as ct
import numpy as np
import pandas as pd
import pytest

import ehatools as eha
from ehatools.adaptive import AdaptiveTuner, tune_adaptive
from ehatools.session import TornLogWarning, read_log

BOX = np.array([[0.0, 1.0]] * 3)
SETTINGS = dict(x0=(0.2, 0.2, 0.2), constraints={"total": 1.5}, seed=5, batch=2)
BUDGET = 30


def fast(g):
    """A fast "plant": min sum (x - 0.8)^2 s.t. x0 + x1 + x2 <= 1.5."""
    g = np.asarray(g, float)
    return {"cost": np.sum((g - 0.8) ** 2, axis=1), "total": g.sum(axis=1)}


def _child(path):
    tune_adaptive(fast, BOX, budget=BUDGET, log=path, **SETTINGS)
    os._exit(0)


def _lines(path):
    try:
        with open(path, "rb") as fh:
            return fh.read().count(b"\n")
    except FileNotFoundError:
        return 0


def _told(path):
    _, records, _ = read_log(path)
    return [r for r in records if r["event"] == "tell"]


def test_kill_and_resume_at_20_random_points(tmp_path):
    """A session in a subprocess is killed with SIGKILL at 20 random points (while it proposes,
    evaluates or writes; some during the replay of a resume) and resumed each time; the final
    history equals the uninterrupted run's, and no experiment is lost or repeated."""
    ref = tune_adaptive(fast, BOX, budget=BUDGET, **SETTINGS)
    path = str(tmp_path / "session.jsonl")
    ctx = mp.get_context("fork")
    rng = np.random.default_rng(18)
    total = 1 + 2 * ref.n_rounds
    kills = 0
    for target in np.sort(rng.integers(2, total, 20)):
        p = ctx.Process(target=_child, args=(path,))
        p.start()
        t_end = time.monotonic() + 20.0
        while _lines(path) < target and p.is_alive() and time.monotonic() < t_end:
            time.sleep(0.0005)
        time.sleep(rng.uniform(0.0, 0.01))
        if p.is_alive():
            p.kill()                       # SIGKILL
            kills += 1
        p.join()
    assert kills >= 10                     # most kills hit a running session
    before = open(path, "rb").read()
    res = tune_adaptive(fast, BOX, budget=BUDGET, log=path, **SETTINGS)
    assert open(path, "rb").read().startswith(before)      # only appended to
    pd.testing.assert_frame_equal(res.history, ref.history)
    np.testing.assert_array_equal(res.gains, ref.gains)
    told = _told(path)
    assert [t["round"] for t in told] == list(range(1, ref.n_rounds + 1))   # none lost, none repeated
    assert sum(len(t["gains"]) for t in told) == BUDGET
    assert AdaptiveTuner.resume(path).n_told == BUDGET


def test_ask_untold_is_asked_again_and_resume_proposes_the_same(tmp_path):
    path = str(tmp_path / "s.jsonl")
    ref = AdaptiveTuner(BOX, x0=(0.2, 0.2, 0.2), constraints={"total": 1.5}, seed=2)
    t = AdaptiveTuner(BOX, x0=(0.2, 0.2, 0.2), constraints={"total": 1.5}, seed=2, log=path)
    for _ in range(4):
        g = ref.ask(3)
        ref.tell(g, fast(g))
        g2 = t.ask(3)
        t.tell(g2, fast(g2))
    lost = t.ask(3)                         # asked, never told: the "kernel crashes"
    del t
    r = AdaptiveTuner.resume(path)
    assert r.n_told == ref.n_told
    again = r.ask(3)
    np.testing.assert_array_equal(again, lost)
    np.testing.assert_array_equal(again, ref.ask(3))


def test_torn_last_line_is_dropped_with_a_warning_never_misread(tmp_path):
    full = str(tmp_path / "full.jsonl")
    ref = tune_adaptive(fast, BOX, budget=BUDGET, log=full, **SETTINGS)
    raw = open(full, "rb").read()
    ends = [i for i, c in enumerate(raw) if c == ord("\n")]
    for cut_line in (len(ends) - 1, len(ends) // 2):           # the last line, a middle one
        start = ends[cut_line - 1] + 1
        for frac in (0.1, 0.5, 0.99):
            cut = start + int(frac * (ends[cut_line] - start))
            path = str(tmp_path / f"torn_{cut_line}_{frac}.jsonl")
            with open(path, "wb") as fh:
                fh.write(raw[:cut])
            with pytest.warns(TornLogWarning, match="partial write"):
                t = AdaptiveTuner.resume(path)
            told_before = t.n_told
            with pytest.warns(TornLogWarning):
                res = tune_adaptive(fast, BOX, budget=BUDGET, log=path, **SETTINGS)
            pd.testing.assert_frame_equal(res.history, ref.history)
            after = open(path, "rb").read()
            assert after.startswith(raw[:cut])                   # never truncated or rewritten
            _, records, torn = read_log(path)                    # readable again: marker skips the fragment
            assert not torn and told_before <= BUDGET
            assert sum(len(r["gains"]) for r in records if r["event"] == "tell") == BUDGET


def test_a_corrupt_middle_line_is_refused(tmp_path):
    path = str(tmp_path / "s.jsonl")
    tune_adaptive(fast, BOX, budget=12, log=path, **SETTINGS)
    lines = open(path, "rb").read().split(b"\n")
    lines[2] = lines[2][:10]
    bad = str(tmp_path / "bad.jsonl")
    open(bad, "wb").write(b"\n".join(lines))
    with pytest.raises(ValueError, match="line 3 .* is corrupt"):
        AdaptiveTuner.resume(bad)


def _unchanged(path, fn, match):
    before = open(path, "rb").read() if os.path.exists(path) else None
    with pytest.raises(ValueError, match=match):
        fn()
    after = open(path, "rb").read() if os.path.exists(path) else None
    assert after == before


def test_bad_input_is_one_clear_value_error_and_the_file_is_kept(tmp_path):
    missing = str(tmp_path / "no_such_folder" / "s.jsonl")
    _unchanged(missing, lambda: tune_adaptive(fast, BOX, budget=10, log=missing, **SETTINGS), "does not exist")
    assert not os.path.exists(os.path.dirname(missing))
    csv = str(tmp_path / "record.csv")
    shutil.copy(os.path.join(os.path.dirname(__file__), "..", "data", "eha_multisine.csv"), csv)
    _unchanged(csv, lambda: AdaptiveTuner.resume(csv), "not a session log")
    _unchanged(csv, lambda: tune_adaptive(fast, BOX, budget=10, log=csv, **SETTINGS), "not a session log")
    path = str(tmp_path / "s.jsonl")
    tune_adaptive(fast, BOX, budget=10, log=path, **SETTINGS)
    _unchanged(path, lambda: tune_adaptive(fast, BOX, budget=20, log=path, **{**SETTINGS, "seed": 6}),
               "written with seed = 5, not 6")
    _unchanged(path, lambda: tune_adaptive(fast, BOX, budget=20, log=path, **{**SETTINGS, "constraints": {"total": 1.4}}),
               "constraints")
    old = str(tmp_path / "old.jsonl")
    lines = open(path).read().splitlines()
    head = json.loads(lines[0])
    head["version"] = 1
    open(old, "w").write("\n".join([json.dumps(head)] + lines[1:]) + "\n")
    _unchanged(old, lambda: AdaptiveTuner.resume(old), "tuner version 1")
    model = eha.arx(eha.read_csv(os.path.join(os.path.dirname(__file__), "..", "data", "eha_multisine.csv"))[:1001], 3, 3, 1)
    B = [[0.1, 6], [0, 1], [0, 0.3]]
    for kw, match in [(dict(safe_model=ct.tf([1], [1, 1])), "safe_model: plant must be discrete"),
                      (dict(safe_model=ct.rss(2, 2, 2, dt=0.05)), "safe_model: plant must be SISO"),
                      (dict(safe_model=model, safe_limits={"Ms": 2.0, "overshoot": 5}), "unknown name 'overshoot'"),
                      (dict(safe_model=model, safe_limits={"stable": False}), "'stable' must be True"),
                      (dict(safe_limits={"Ms": 2.0}), "without safe_model")]:
        p2 = str(tmp_path / "gate.jsonl")
        _unchanged(p2, lambda: tune_adaptive(fast, B, x0=(1, 0, 0), budget=10, log=p2, **kw), match)
        assert not os.path.exists(p2)


def test_failed_experiments_are_recorded_and_the_session_goes_on():
    calls = []

    def flaky(g):
        calls.append(len(g))
        if np.any(g[:, 0] > 0.6):
            raise RuntimeError("rig tripped")
        out = fast(g)
        out["cost"] = np.where(g[:, 1] > 0.7, np.nan, out["cost"])
        return out

    res = tune_adaptive(flaky, BOX, budget=BUDGET, **SETTINGS)
    h = res.history
    assert res.n_evaluations == BUDGET == sum(calls) == len(h)
    failed = res.details["failed"] != ""
    assert res.n_failed == failed.sum() > 0
    assert set(res.details.loc[failed, "failed"]) <= {"evaluate raised RuntimeError: rig tripped", "evaluate returned NaN cost"}
    assert (h.loc[failed, "Kp"] > 0.6).any() or (h.loc[failed, "Ki"] > 0.7).any()
    assert not h.loc[failed, "feasible"].any() and np.isinf(h.loc[failed, "cost"]).all()
    assert res.n_unstable == 0
    assert res.feasible and res.gains[0] <= 0.6


def test_max_failures_and_timeout():
    def slow_or_broken(g):
        if np.any(g[:, 2] > 0.5):
            time.sleep(0.5)
        return fast(g)

    res = tune_adaptive(slow_or_broken, BOX, budget=BUDGET, timeout=0.2, **SETTINGS)
    h = res.history
    timed_out = res.details["failed"].str.startswith("timeout")
    assert timed_out.any() and (h.loc[timed_out, "Kd"] > 0.5).any()
    with pytest.warns(UserWarning, match="x0 .* failed"):
        res = tune_adaptive(lambda g: 1 / 0, BOX, budget=BUDGET, max_failures=7, **SETTINGS)
    assert res.stop_reason.startswith("failures") and res.n_failed == res.n_evaluations == 7   # 5 initial + 2
    assert res.details["failed"].str.contains("ZeroDivisionError").all()


def test_safety_gate_never_sends_an_unsafe_gain_set():
    model = eha.arx(eha.read_csv(os.path.join(os.path.dirname(__file__), "..", "data", "eha_multisine.csv"))[:1001], 3, 3, 1)
    ev = eha.evaluator(model, cost="step_ise", constraints={"overshoot": 5.0})
    B = [[0.1, 12], [0, 3], [0, 0.6]]                # a box with many unstable loops
    seen = []

    def rec(g):
        seen.append(np.array(g))
        return ev(g)

    res = tune_adaptive(rec, B, x0=(0.968, 0.04, 0.0091), budget=25, constraints={"overshoot": 5.0}, batch=4,
                        safe_model=model, safe_limits={"stable": True, "Ms": 1.8})
    m = eha.loop_margins(model, np.vstack(seen))
    assert m.stable.all() and np.all(m.Ms <= 1.8)
    assert res.n_unstable == 0
    assert res.info["n_replaced"] == res.details["replaced"].sum() > 0
    plain = tune_adaptive(ev, B, x0=(0.968, 0.04, 0.0091), budget=25, constraints={"overshoot": 5.0}, batch=4)
    assert np.any(eha.loop_margins(model, plain.evaluated).Ms > 1.8)     # without the gate some would be unsafe
