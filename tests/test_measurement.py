"""Tests of ehatools.measurement: sensor (gain, ADC codes, noise) and DAC (saturation, codes)."""

import numpy as np
import pytest

from ehatools.params import EHAParams
from ehatools.measurement import dac, sensor

P = EHAParams()


def test_measurement_switches():
    lsb_cm = P.lsb * P.stroke / P.sensor_span * 100                 # 9.2e-4 cm
    x = np.linspace(0.0, P.stroke - 1e-5, 1001)
    np.testing.assert_allclose(sensor(x, P, noise=False, quantise=False), 100 * x, rtol=1e-14)
    yq = sensor(x, P, noise=False, quantise=True)
    np.testing.assert_allclose(yq / lsb_cm, np.rint(yq / lsb_cm), atol=1e-9)
    assert np.abs(yq - 100 * x).max() <= 0.5 * lsb_cm * (1 + 1e-9)
    # 10 V (full stroke) is one code above the ADC's top code 32767
    assert sensor(P.stroke, P, noise=False) == pytest.approx(100 * P.stroke - lsb_cm, rel=1e-12)
    rng = np.random.default_rng(0)
    yn = sensor(np.full(20000, 0.1), P, rng, noise=True, quantise=False)
    assert np.std(yn - 10.0) == pytest.approx(100 * P.sensor_noise, rel=0.03)
    u = np.array([-12.0, -3.21, 0.0, 4.4444, 12.0])
    np.testing.assert_array_equal(dac(u, P, saturate=False, quantise=False), u)
    us = dac(u, P, saturate=True, quantise=False)
    assert us[0] == -10.0 and us[-1] == 10.0
    uq = dac(u, P, saturate=True, quantise=True)
    np.testing.assert_array_equal(uq / P.lsb, np.rint(uq / P.lsb))
    assert uq.max() <= 10.0 - P.lsb / 2 and np.abs(uq - us).max() <= P.lsb
