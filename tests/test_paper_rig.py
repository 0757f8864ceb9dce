"""Tests of ehatools.paperrig.read_back_paper_rig: eq. (18)'s figures and the emulator calibrated to it."""

import math

import numpy as np
import pytest

from ehatools import paper
from ehatools.paperrig import read_back_paper_rig
from ehatools.validation import integrating_gain


@pytest.fixture(scope="module")
def rb():
    return read_back_paper_rig(n_samples=600, max_nfev=15)


def test_eq18_figures(rb):
    assert rb.integrating_gain == pytest.approx(6.564, abs=1e-3)       # B(1) / A_r(1) / Ts of eq. (18)
    assert rb.pair == pytest.approx(0.6185 + 0.4455j, abs=1e-4)
    assert rb.pair_frequency == pytest.approx(2.167, abs=1e-3) and rb.pair_damping == pytest.approx(0.399, abs=1e-3)
    # omega_h = sqrt(4 beta_e A^2 / (V_t m)) at the implied values reproduces the pair
    p = rb.calibration.params
    w = 2 * math.pi * rb.pair_frequency
    assert math.sqrt(4 * p.bulk_modulus * p.area ** 2 / (p.total_volume * rb.mass_for_pair)) == pytest.approx(w)
    assert math.sqrt(4 * rb.bulk_modulus_for_pair * p.area ** 2 / (p.total_volume * p.mass)) == pytest.approx(w)
    assert rb.flow_full_command == pytest.approx(6.564e-2 * 10 * p.area, rel=1e-3)


def test_pinned_emulator_has_eq18_poles(rb):
    z = complex(rb.arx_pinned.poles()[np.argmax(rb.arx_pinned.poles().imag)])
    assert abs(z - rb.pair) < 0.02                                        # the emulator's ARX331 lands on eq. (18)'s pair
    assert np.min(np.abs(rb.arx_pinned.poles() - 1)) < 1e-3               # and keeps the integrator


def test_free_emulator_reads_back_the_flow(rb):
    frame = rb.to_frame()
    g = frame.loc["emulator, free", "velocity gain [cm/(s V)]"]
    assert 0.7 * rb.integrating_gain < g < 1.05 * rb.integrating_gain
    assert rb.calibration.fit > 80 > rb.pinned.fit                               # the free emulator fits better than the pinned pair
    assert math.isnan(frame.loc["emulator, free", "pair [Hz]"])          # no complex pair in its ARX331


def test_integrating_gain_of_a_pure_integrator():
    assert integrating_gain([1.0, -1.0], [0.0, 0.5], 0.05) == pytest.approx(10.0)
    assert integrating_gain(paper.A, paper.B, paper.TS) == pytest.approx(0.1129 / 0.344 / 0.05, rel=1e-9)


@pytest.mark.parametrize("kw, match", [({"kp": 0.0}, "kp"), ({"amplitude": -1.0}, "amplitude"),
                                       ({"n_samples": 10}, "n_samples"), ({"kp": 50.0}, "unstable"),
                                       ({"amplitude": 10.0}, "stroke"), ({"params": 3}, "EHAParams")])
def test_bad_input(kw, match):
    with pytest.raises(ValueError, match=match):
        read_back_paper_rig(**kw)
