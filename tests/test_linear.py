"""Per-scenario linear models: Jacobian + ZOH against an ARX identified from that scenario's emulated data."""

import numpy as np
import pytest

from ehatools.arxmodel import arx
from ehatools.params import EHAParams
from ehatools.experiment import MultisineDesign, identification_experiment
from ehatools.iodata import IOData
from ehatools.linear import linearise
from ehatools.uncertainty import sample_scenarios

TS = 0.05
W = np.linspace(0.05, 0.5 * np.pi / TS, 200)        # up to 0.5 pi/Ts [rad/s]
# tolerances (relative |H|, degrees): the multisine excites up to 2 Hz (12.6 rad/s); above it the
# ARX extrapolates and the difference grows with frequency
MAG_TOL, PHASE_TOL = 0.15, 10.0                     # up to 0.5 pi/Ts = 31.4 rad/s
BAND_MAG_TOL, BAND_PHASE_TOL = 0.10, 5.0            # inside the excited band (<= 2 Hz)


@pytest.mark.parametrize("params", [EHAParams()] + list(sample_scenarios(2, seed=4)))
def test_linear_model_matches_arx_of_the_scenario(params):
    lin = linearise(params, Ts=TS)
    assert lin.dt == TS and lin.ninputs == 1 and lin.noutputs == 1
    exp = identification_experiment(MultisineDesign(), params, method="rosenbrock")   # the shipped experiment on this rig
    model = arx(IOData(exp.u, exp.y, TS).detrend(), 2, 2, 1)         # integrator + valve lag
    z = np.exp(1j * W * TS)
    h_lin, h_arx = lin(z), model.to_tf()(z)
    ratio = h_arx / h_lin
    mag_err, phase_err = np.abs(np.abs(ratio) - 1), np.degrees(np.abs(np.angle(ratio)))
    assert mag_err.max() < MAG_TOL and phase_err.max() < PHASE_TOL
    band = W <= 2 * np.pi * max(MultisineDesign().frequencies)
    assert mag_err[band].max() < BAND_MAG_TOL and phase_err[band].max() < BAND_PHASE_TOL


def test_linear_model_structure():
    p = EHAParams()
    lin = linearise(p, Ts=TS)
    # an integrator (pole at z = 1) and the valve lag exp(-Ts/tau_v)
    poles = np.sort_complex(lin.poles())
    assert np.min(np.abs(poles - 1)) < 1e-6
    assert np.min(np.abs(poles - np.exp(-TS / p.valve_tau))) < 1e-3
    # low-frequency velocity gain = K sqrt(P_s) / (A_p u_max) [m/s per V] -> cm
    kv = p.flow_gain * np.sqrt(p.supply_pressure) / (p.area * p.u_max) * 100
    w = 0.01
    h = lin(np.exp(1j * w * TS))
    assert abs(h) * w == pytest.approx(kv, rel=0.01)
    # friction sits on the hydraulic resonance, far above 0.5 pi/Ts: the three Jacobians agree there
    z = np.exp(1j * W * TS)
    for mode in ("viscous", False):
        np.testing.assert_allclose(linearise(p, Ts=TS, friction=mode)(z), lin(z), rtol=0.10)


def test_bad_input():
    with pytest.raises(ValueError, match="Ts"):
        linearise(EHAParams(), Ts=0.0)
    with pytest.raises(ValueError, match="friction"):
        linearise(EHAParams(), friction="stribeck")
    with pytest.raises(ValueError, match="x0"):
        linearise(EHAParams(), x0=(0.0, 0, 0, 0))
