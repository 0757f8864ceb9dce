"""Gains x scenarios in one batch: equal to a per-scenario loop, chunking, executors, bad input."""

from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from dataclasses import replace

import numpy as np
import pytest

import ehatools as eha
from ehatools import paper
from ehatools.emulator import ParamColumns
from ehatools.params import EHAParams
from ehatools.emulated_loop import run_closed_loop
from ehatools.scenarios import ScenarioResponse, run_scenarios
from ehatools.uncertainty import sample_scenarios

GAINS = paper.D_LARGE.gains[::97]                 # 17 gain sets spread over D'
KW = dict(duration=2.0)


@pytest.fixture(scope="module")
def scenarios():
    return sample_scenarios(4, seed=11) + (EHAParams(),)


@pytest.fixture(scope="module")
def serial(scenarios):
    return run_scenarios(GAINS, scenarios, **KW)


def _fields(res):
    out = {"ise": res.ise, "iae": res.integrals.iae, "itae": res.integrals.itae, "peak_u": res.peak_u}
    out.update({k: getattr(res.step, k) for k in ("overshoot", "rise_time", "settling_time", "peak")})
    return out


def test_batch_equals_per_scenario_loop(scenarios, serial):
    assert isinstance(serial, ScenarioResponse)
    assert serial.ise.shape == (len(scenarios), len(GAINS)) and serial.peak_u.shape == serial.ise.shape
    for i, s in enumerate(scenarios):
        one = run_closed_loop(GAINS, params=s, **KW)
        np.testing.assert_allclose(serial.ise[i], one.ise, rtol=1e-12, atol=0)
        np.testing.assert_allclose(serial.integrals.itae[i], one.integrals.itae, rtol=1e-12, atol=0)
        np.testing.assert_allclose(serial.step.overshoot[i], one.step.overshoot, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(serial.peak_u[i], np.abs(one.u).max(axis=1), rtol=1e-12, atol=0)
    # the scenarios really differ (the test could fail if they were ignored)
    assert np.ptp(serial.ise, axis=0).max() > 1e-3
    assert serial.n_sub is None                                # the Rosenbrock method steps per column
    rk4 = run_scenarios(GAINS[:2], scenarios, method="rk4", **KW)
    assert rk4.n_sub.shape == (len(scenarios),) and len(set(rk4.n_sub)) > 1
    for i, s in enumerate(scenarios):
        one = run_closed_loop(GAINS[:2], params=s, method="rk4", **KW)
        np.testing.assert_allclose(rk4.ise[i], one.ise, rtol=1e-12, atol=0)


def test_traces_and_sine(scenarios):
    res = run_scenarios(GAINS[:3], scenarios[:2], reference="sine", traces=True, **KW)
    one = run_closed_loop(GAINS[:3], params=scenarios[1], reference="sine", **KW)
    assert res.step is None and res.y.shape == (2, 3, 40)
    np.testing.assert_array_equal(res.y[1], one.y)
    np.testing.assert_array_equal(res.u[1], one.u)
    # a Response with a scenario axis: its table, long frame and figure
    assert isinstance(res, eha.Response) and res.set_shape == (2, 3)
    c = res.criteria()
    assert c.axes == ("scenario", "set") and c.names == ["sine_ise", "sine_iae", "sine_itae", "sine_peak_u"]
    np.testing.assert_allclose(c["sine_ise"][1], one.criteria()["sine_ise"], rtol=1e-12)   # sums in another order
    df = res.to_frame()
    assert len(df) == 2 * 3 * 40 and list(df.columns[:2]) == ["scenario", "set"]
    assert len(res.plot(sets=[0, 4])[0].lines) >= 2


@pytest.mark.parametrize("chunk_size", [1, 7, 30, 10_000])
def test_bit_identical_whatever_the_chunking(scenarios, serial, chunk_size):
    res = run_scenarios(GAINS, scenarios, chunk_size=chunk_size, **KW)
    for k, v in _fields(serial).items():
        np.testing.assert_array_equal(_fields(res)[k], v, err_msg=k)


def test_process_pool_bit_identical(scenarios, serial):
    with ProcessPoolExecutor(2) as ex:
        res = run_scenarios(GAINS, scenarios, chunk_size=20, executor=ex, **KW)
    assert res.settings["n_chunks"] > 2
    for k, v in _fields(serial).items():
        np.testing.assert_array_equal(_fields(res)[k], v, err_msg=k)


def test_dask_bit_identical(scenarios, serial):
    distributed = pytest.importorskip("dask.distributed")   # installed by .ci/run (extra "distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        res = run_scenarios(GAINS, scenarios, chunk_size=25, executor=client.get_executor(), **KW)
    for k, v in _fields(serial).items():
        np.testing.assert_array_equal(_fields(res)[k], v, err_msg=k)


class _FailOn(ThreadPoolExecutor):
    """Executor whose k-th submitted chunk raises."""

    def __init__(self, k):
        super().__init__(2)
        self.k, self.count = k, 0

    def submit(self, fn, *args, **kw):
        self.count += 1
        if self.count - 1 == self.k:
            def boom(*a, **k):
                raise MemoryError("worker lost")
            return super().submit(boom, *args)
        return super().submit(fn, *args, **kw)


def test_failing_chunk_names_its_index(scenarios):
    with _FailOn(3) as ex, pytest.raises(RuntimeError, match=r"chunk 3 of \d+ .*MemoryError: worker lost"):
        run_scenarios(GAINS, scenarios, chunk_size=10, executor=ex, **KW)


def test_too_stiff_scenario_names_index_and_parameters(scenarios):
    stiff = replace(EHAParams(), friction_vs=1e-9)
    with pytest.raises(ValueError, match=r"scenario 2 is too stiff.*friction_vs=1e-09"):
        run_scenarios(GAINS[:2], [scenarios[0], scenarios[1], stiff], method="rk4", **KW)


def test_rosenbrock_step_limit_names_the_scenario(scenarios, monkeypatch):
    from ehatools import emulator
    monkeypatch.setattr(emulator, "MAX_STEPS", 2)
    with pytest.raises(ValueError, match=r"too stiff for the Rosenbrock integrator at column \d+, sample \d+ "
                                         r"\(scenario \d+: EHAParams\("):
        run_scenarios(GAINS[:2], scenarios[:2], **KW)


def test_bad_scenario_batches():
    with pytest.raises(ValueError, match="scenarios\\[1\\] must be an EHAParams"):
        run_scenarios(GAINS[:2], [EHAParams(), {"mass": 3}], **KW)
    with pytest.raises(ValueError, match="differ in sensor_noise"):
        run_scenarios(GAINS[:2], [EHAParams(), EHAParams(sensor_noise=0.0)], **KW)
    with pytest.raises(ValueError, match="chunk_size"):
        run_scenarios(GAINS[:2], [EHAParams()], chunk_size=0, **KW)
    with pytest.raises(ValueError, match="at least one"):
        run_scenarios(GAINS[:2], [], **KW)
    with pytest.raises(ValueError, match="index"):
        ParamColumns([EHAParams()], [0, 1])


def test_step_batch_substeps_per_column():
    from ehatools.emulator import step_batch
    scen = [EHAParams(mass=7.0, coulomb_friction=400.0), EHAParams(), EHAParams(mass=20.0)]
    pc = ParamColumns(scen, [0, 0, 1, 2])
    x = np.array([[0.15, 0.16, 0.15, 0.14], [0.0, 0.1, -0.05, 0.02], [0.0, 1e6, -2e6, 0.0], [0.0, 0.3, -0.2, 0.5]])
    u = np.array([1.0, -2.0, 3.0, 0.5])
    n_sub = np.array([90, 90, 40, 25])
    out = step_batch(x, u, 0.05, pc, d=0.0, n_sub=n_sub, method="rk4")
    for j in range(4):
        one = step_batch(x[:, [j]], u[j], 0.05, scen[pc.index[j]], d=0.0, n_sub=int(n_sub[j]), method="rk4")
        np.testing.assert_array_equal(out[:, [j]], one)
    with pytest.raises(ValueError, match="non-increasing"):
        step_batch(x, u, 0.05, pc, n_sub=n_sub[::-1], method="rk4")
