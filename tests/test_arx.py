"""Tests for ehatools.arxmodel against MATLAB's published numbers, scipy and python-control."""

from decimal import Decimal
from pathlib import Path

import control as ct
import numpy as np
import pytest
from scipy import signal

from ehatools import paper
from ehatools.arxmodel import ARXModel, arx, check_excitation, fpe_current, fpe_paper
from ehatools.iodata import IOData

DATA = Path(__file__).resolve().parents[1] / "data"


def printed(x, sig):
    """Round x to `sig` significant digits, as MATLAB prints it."""
    return float(f"{x:.{sig}g}")


def agrees_to_print(value, printed_str):
    """True if `value` rounds to `printed_str` (half a unit in its last place)."""
    d = Decimal(printed_str)
    half = Decimal(1).scaleb(d.as_tuple().exponent) / 2
    return abs(Decimal(repr(float(value))) - d) <= half


@pytest.fixture(scope="module")
def dryer300():
    raw = np.loadtxt(DATA / "dryer.dat")
    return IOData(raw[:, 0], raw[:, 1], 0.08)[:300].detrend()


def simulate_arx(A, B, u, e=None):
    """Independent reference: the ARX difference equation as an explicit loop."""
    N = u.size
    y = np.zeros(N)
    for t in range(N):
        acc = 0.0 if e is None else e[t]
        for i in range(1, len(A)):
            if t - i >= 0:
                acc -= A[i] * y[t - i]
        for j in range(len(B)):
            if t - j >= 0:
                acc += B[j] * u[t - j]
        y[t] = acc
    return y


# ------------------------------------------------------------------ MATLAB conformance
def test_dryer_matches_matlab(dryer300):
    m = arx(dryer300, 2, 2, 3)
    for got, want in zip(m.A, ["1", "-1.274", "0.3935"]):
        assert agrees_to_print(got, want), (got, want)
    for got, want in zip(m.B, ["0", "0", "0", "0.06662", "0.04448"]):
        assert agrees_to_print(got, want), (got, want)
    assert m.B.size == 5 and (m.na, m.nb, m.nk) == (2, 2, 3)
    assert printed(m.loss, 6) == 0.00166284
    assert printed(m.fpe, 6) == 0.00170718
    assert m.N == 300 and m.n_params == 4


def test_dryer_str_matlab_style(dryer300):
    s = str(arx(dryer300, 2, 2, 3))
    assert "A(q) = 1 - 1.274 q^-1 + 0.3935 q^-2" in s
    assert "B(q) = 0.06662 q^-3 + 0.04448 q^-4" in s
    assert "Loss function 0.00166284 and FPE 0.00170718" in s


def test_dryer_lstsq_reference(dryer300):
    """Against an explicit regressor solved by numpy's SVD least squares."""
    u, y = dryer300.u, dryer300.y
    rows = np.arange(4, 300)      # nmax = max(na, nb + nk - 1) = 4
    Phi = np.column_stack([-y[rows - 1], -y[rows - 2], u[rows - 3], u[rows - 4]])
    th, *_ = np.linalg.lstsq(Phi, y[rows], rcond=None)
    m = arx(dryer300, 2, 2, 3)
    np.testing.assert_allclose(m.theta, th, rtol=1e-12)
    res = y[rows] - Phi @ th
    assert m.loss == pytest.approx(res @ res / 300, rel=1e-12)
    # covariance = lambda (Phi'Phi)^-1 with lambda = SSE/(rows - d)
    np.testing.assert_allclose(m.cov, res @ res / (296 - 4) * np.linalg.inv(Phi.T @ Phi), rtol=1e-9)


def test_criteria_definitions(dryer300):
    m = arx(dryer300, 2, 2, 3)
    V, d, N = m.loss, 4, 300
    assert m.fpe == pytest.approx(V * (1 + 2 * d / N), rel=1e-15)
    assert m.fpe_matlab == pytest.approx(V * (1 + d / N) / (1 - d / N), rel=1e-15)
    assert m.naic == pytest.approx(np.log(V) + 2 * d / N, rel=1e-14)
    assert m.aic == pytest.approx(N * np.log(V) + 2 * d + N * (np.log(2 * np.pi) + 1), rel=1e-14)
    assert m.bic == pytest.approx(N * np.log(V) + N * (np.log(2 * np.pi) + 1) + d * np.log(N),
                                  rel=1e-14)


def test_paper_fpe_pair():
    """Paper: loss 0.0209026, FPE 0.0211532 with d = 6, N = 1001 -> paper-era FPE."""
    assert agrees_to_print(fpe_paper(paper.LOSS, paper.N_PARAMS, paper.N_ESTIMATION), "0.0211532")
    assert not agrees_to_print(fpe_current(paper.LOSS, paper.N_PARAMS, paper.N_ESTIMATION),
                               "0.0211532")


# ------------------------------------------------------------------ exact recovery
def true_model():
    # integrator * stable pair: A = (1 - q^-1)(1 - 1.2 q^-1 + 0.5 q^-2)
    A = np.convolve([1, -1], [1, -1.2, 0.5])
    B = np.array([0.0, 0.4, -0.3, 0.15])
    return A, B


def test_exact_recovery_integrator():
    A, B = true_model()
    rng = np.random.default_rng(2)
    u = rng.normal(size=400)
    y = simulate_arx(A, B, u)
    m = arx(IOData(u, y, 0.05), 3, 3, 1)
    np.testing.assert_allclose(m.A, A, rtol=0, atol=1e-9)
    np.testing.assert_allclose(m.B, B, rtol=0, atol=1e-9)
    assert m.loss < 1e-20


def test_no_zero_padding_of_first_rows():
    """With zero padding the first rows would see a fake y(-1)=0 and bias theta."""
    A, B = np.array([1.0, -0.5]), np.array([0.0, 1.0])
    rng = np.random.default_rng(3)
    u = rng.normal(size=50)
    y = simulate_arx(A, B, u) + 5.0     # constant offset -> past of the record is not zero
    y[0] = 100.0                        # garbage first sample; never used as target when dropped
    m = arx(IOData(u, y, 1.0), 1, 1, 1)
    rows = np.arange(1, 50)
    Phi = np.column_stack([-y[rows - 1], u[rows - 1]])
    th, *_ = np.linalg.lstsq(Phi, y[rows], rcond=None)
    np.testing.assert_allclose(m.theta, th, rtol=1e-12)


def test_nk_zero_and_na_zero():
    rng = np.random.default_rng(4)
    u = rng.normal(size=200)
    y = 0.7 * u + 0.2 * np.concatenate([[0], u[:-1]])  # FIR, nk = 0
    m = arx(IOData(u, y, 0.1), 0, 2, 0)
    np.testing.assert_allclose(m.B, [0.7, 0.2], atol=1e-12)
    np.testing.assert_array_equal(m.A, [1.0])


# ------------------------------------------------------------------ LTI views
def test_to_tf_eq18_poles_zeros():
    m = ARXModel(paper.A, paper.B, paper.TS)
    assert (m.na, m.nb, m.nk) == (3, 3, 1)
    G = m.to_tf()
    assert G.dt == paper.TS
    p = np.sort_complex(G.poles())
    np.testing.assert_allclose(p, np.sort_complex([1, 0.6185 + 0.4455j, 0.6185 - 0.4455j]),
                               atol=1e-4)
    z = np.sort_complex(G.zeros())
    np.testing.assert_allclose(z, np.sort_complex([0.7513 + 0.4743j, 0.7513 - 0.4743j]),
                               atol=1e-4)
    np.testing.assert_allclose(np.sort_complex(m.poles()), p, atol=1e-10)
    np.testing.assert_allclose(np.sort_complex(m.zeros()), z, atol=1e-10)
    # same object as the paper module's own definition
    Gp = paper.eq18_tf()
    np.testing.assert_allclose(np.sort_complex(Gp.poles()), p, atol=1e-10)


def test_to_tf_delay_and_dcgain(dryer300):
    m = arx(dryer300, 2, 2, 3)
    G = m.to_tf()
    # B/A at z = 1 (q^-1 = 1): sum(B)/sum(A)
    assert ct.dcgain(G) == pytest.approx(m.B.sum() / m.A.sum(), rel=1e-12)
    # delay nk = 3 with 2 poles of A: 2 extra poles at the origin (4 in total)
    p = G.poles()
    assert p.size == 4 and np.sum(np.abs(p) < 1e-12) == 2
    # impulse response starts after nk samples
    h = signal.lfilter(m.B, m.A, np.r_[1.0, np.zeros(9)])
    _, yi = ct.impulse_response(G, T=np.arange(10) * m.Ts)
    np.testing.assert_allclose(np.squeeze(yi) * m.Ts, h, atol=1e-12)  # ct scales by 1/dt
    assert np.all(h[:3] == 0) and h[3] != 0


def test_to_tf_matches_simulation(dryer300):
    m = arx(dryer300, 2, 2, 3)
    G = m.to_tf()
    u = dryer300.u
    resp = ct.forced_response(G, T=dryer300.t - dryer300.t0, U=u)
    np.testing.assert_allclose(np.squeeze(resp.outputs), m.simulate(u), atol=1e-10)
    np.testing.assert_allclose(m.simulate(dryer300), simulate_arx(m.A, m.B, u), atol=1e-10)


def test_simulate_with_past_values():
    A, B = true_model()
    rng = np.random.default_rng(5)
    u = rng.normal(size=60)
    y = simulate_arx(A, B, u)
    m = ARXModel(A, B, 1.0)
    k = 10   # restart the simulation at sample k from the true past values
    ys = m.simulate(u[k:], y_past=y[k - 1::-1][:3], u_past=u[k - 1::-1][:3])
    np.testing.assert_allclose(ys, y[k:], atol=1e-10)
    # free response: simulate(u) + F x0 spans every initial condition
    F = m.free_response(50)
    x0, *_ = np.linalg.lstsq(F, y[k:] - m.simulate(u[k:]), rcond=None)
    np.testing.assert_allclose(m.simulate(u[k:]) + F @ x0, y[k:], atol=1e-8)


def test_predict_rows_and_loss(dryer300):
    m = arx(dryer300, 2, 2, 3)
    yhat = m.predict(dryer300)
    assert yhat.size == 300 - m.nmax
    e = dryer300.y[m.nmax:] - yhat
    assert e @ e / dryer300.N == pytest.approx(m.loss, rel=1e-12)
    with pytest.raises(ValueError, match="start"):
        m.predict(dryer300, start=1)


# ------------------------------------------------------------------ errors
def test_constant_input_rejected():
    d = IOData(np.ones(100), np.arange(100.0), 0.1)
    with pytest.raises(ValueError, match="input 'u' is constant .*does not excite the system"):
        arx(d, 2, 2, 1)


def test_rank_deficient_regressor_rejected():
    u = np.tile([1.0, -1.0], 50)    # excites one frequency: not enough for 4 B-coefficients
    y = signal.lfilter([0, 1.0], [1, -0.5], u)
    with pytest.raises(ValueError, match="rank deficient.*does not excite"):
        arx(IOData(u, y, 0.1), 0, 4, 1)


def test_orders_too_big():
    rng = np.random.default_rng(6)
    d = IOData(rng.normal(size=10), rng.normal(size=10), 0.1)
    with pytest.raises(ValueError, match=r"N = 10 for na = 3, nb = 3, nk = 2 .*at least 11"):
        arx(d, 3, 3, 2)
    with pytest.raises(ValueError, match="at least"):
        check_excitation(d, 5, 5, 1)


@pytest.mark.parametrize("orders, msg", [((-1, 1, 1), "na must be >= 0"), ((1, 0, 1), "nb must be >= 1"),
                                          ((1, 1, -1), "nk must be >= 0"), ((1.5, 1, 1), "na must be an integer"),
                                          ((1, True, 1), "nb must be an integer")])
def test_bad_orders(orders, msg):
    rng = np.random.default_rng(7)
    d = IOData(rng.normal(size=50), rng.normal(size=50), 0.1)
    with pytest.raises(ValueError, match=msg):
        arx(d, *orders)


def test_model_validation():
    with pytest.raises(ValueError, match="A must start with 1"):
        ARXModel([2.0, 1.0], [0, 1.0], 0.1)
    with pytest.raises(ValueError, match="nk"):
        ARXModel([1.0, 1.0], [1.0, 1.0], 0.1, nk=1)
    with pytest.raises(ValueError, match="Ts"):
        ARXModel([1.0], [0, 1.0], 0.0)
    m = ARXModel(np.array([1.0, -0.5]), np.array([0.0, 1.0]), 0.1)
    assert m.loss is None and m.fpe is None and m.aic is None
    with pytest.raises(AttributeError):
        m.Ts = 1.0


def test_fpe_arguments_checked():
    with pytest.raises(ValueError, match="needs N > d"):
        fpe_current(1.0, 5, 5)
    with pytest.raises(ValueError, match="N must be > 0"):
        fpe_paper(1.0, 5, 0)
    with pytest.raises(ValueError, match="loss V"):
        fpe_paper(float("nan"), 6, 1001)
    with pytest.raises(ValueError, match="d must be >= 0"):
        fpe_current(1.0, -1, 10)


# ------------------------------------------------------------------ divergence and argument types
def test_simulate_of_a_diverging_model_raises_naming_pole_and_sample():
    m = ARXModel(A=[1, -1.5], B=[0, 1], Ts=0.05)
    u = np.random.default_rng(0).normal(size=2000)
    with np.errstate(over="ignore", invalid="ignore"):
        first_bad = int(np.flatnonzero(~np.isfinite(signal.lfilter(m.B, m.A, u)))[0])   # scipy reference
    with pytest.raises(ValueError, match=rf"diverges \(largest \|pole\| = 1\.5 .*sample {first_bad} of 2000"):
        m.simulate(u)
    with pytest.raises(ValueError, match=r"diverges \(largest \|pole\| = 1\.5"):
        m.simulate(u, y_past=[1.0])
    with pytest.raises(ValueError, match="free_response: the model's simulation diverges"):
        m.free_response(2000)
    np.testing.assert_array_equal(m.simulate(u[:100]), signal.lfilter(m.B, m.A, u[:100]))  # finite: unchanged


@pytest.mark.parametrize("Ts", ["a", None, True, [0.05], complex(0.05, 0)])
def test_non_numeric_sampling_time_is_a_value_error_naming_ts(Ts):
    with pytest.raises(ValueError, match="Ts must be a finite number"):
        ARXModel(A=[1, -0.5], B=[0, 1], Ts=Ts)


def test_criteria_are_none_without_n_or_loss():
    m = ARXModel(A=[1, -0.5], B=[0, 1], Ts=0.05, loss=0.1)           # N missing: not estimated
    assert (m.fpe, m.fpe_matlab, m.naic, m.aic, m.bic) == (None,) * 5
    assert "FPE" not in str(m)
    m = ARXModel(A=[1, -0.5], B=[0, 1], Ts=0.05, loss=0.1, N=100)
    assert m.fpe == pytest.approx(0.1 * (1 + 2 * 2 / 100), rel=1e-15)
