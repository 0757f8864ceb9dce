"""Uncertainty model: ranges, seeded scenario sampling, bad ranges."""

import numpy as np
import pytest

from ehatools.params import EHAParams
from ehatools.uncertainty import DEFAULT_RANGES, Range, UncertaintyModel, one_at_a_time, sample_scenarios


def test_nominal_inside_and_samples_inside_ranges():
    model = UncertaintyModel()
    nom = EHAParams()
    scen = sample_scenarios(64, model, seed=3)
    assert len(scen) == 64 and all(isinstance(s, EHAParams) for s in scen)
    for name, rg in DEFAULT_RANGES.items():
        v = np.array([getattr(s, name) for s in scen])
        assert rg.low <= getattr(nom, name) <= rg.high
        assert v.min() >= rg.low and v.max() <= rg.high
        # Latin hypercube: the values' CDF (computed here from the distribution, not by the
        # package) puts exactly one of the 64 samples in each stratum [k/64, (k+1)/64)
        if rg.distribution == "uniform":
            F = (v - rg.low) / (rg.high - rg.low)
        elif rg.distribution == "loguniform":
            F = np.log(v / rg.low) / np.log(rg.high / rg.low)
        else:
            from scipy import stats

            from ehatools.uncertainty import _BETA_LOW
            F = stats.beta.cdf((v - rg.low) / (rg.high - rg.low), *_BETA_LOW)
        np.testing.assert_array_equal(np.sort(np.floor(F * 64 + 1e-9).astype(int)), np.arange(64), err_msg=name)
    # fields that are not varied stay nominal
    assert {s.bore for s in scen} == {nom.bore} and {s.sensor_noise for s in scen} == {nom.sensor_noise}


def test_latin_hypercube_stratifies_and_is_seeded():
    scen = sample_scenarios(20, seed=5)
    m = np.array([s.mass for s in scen])
    rg = DEFAULT_RANGES["mass"]
    strata = np.floor((m - rg.low) / (rg.high - rg.low) * 20).astype(int)
    assert sorted(strata) == list(range(20))                    # one point per stratum
    again = sample_scenarios(20, seed=5)
    assert again == scen and sample_scenarios(20, seed=6) != scen


def test_bulk_modulus_skewed_low():
    beta = np.array([s.bulk_modulus for s in sample_scenarios(512, seed=0)])
    rg = DEFAULT_RANGES["bulk_modulus"]
    mid = 0.5 * (rg.low + rg.high)
    assert np.median(beta) < mid and np.mean(beta < mid) > 0.7   # Beta(1.5, 3): 76 % below the middle
    lk = np.array([s.leakage for s in sample_scenarios(512, seed=0)])
    assert np.median(lk) == pytest.approx(1e-12, rel=0.15)        # log-uniform 1e-13..1e-11


def test_sobol_power_of_two():
    scen = sample_scenarios(16, method="sobol", seed=2)
    assert len(scen) == 16
    with pytest.raises(ValueError, match="power of 2"):
        sample_scenarios(10, method="sobol")
    with pytest.raises(ValueError, match="method"):
        sample_scenarios(8, method="grid")
    with pytest.raises(ValueError, match="positive integer"):
        sample_scenarios(0)


def test_one_at_a_time():
    oat = one_at_a_time()
    lo, hi = oat["mass"]
    assert lo.mass == DEFAULT_RANGES["mass"].low and hi.mass == DEFAULT_RANGES["mass"].high
    assert lo.bulk_modulus == EHAParams().bulk_modulus


@pytest.mark.parametrize("name, rg, match", [
    ("mass", Range(20.0, 7.0), "mass.*smaller"),                       # inverted
    ("mass", Range(-1.0, 20.0), "mass.*> 0"),                           # negative mass
    ("bulk_modulus", Range(0.0, 1e9), "bulk_modulus.*> 0"),             # zero bulk modulus
    ("supply_pressure", Range(float("nan"), 75e5), "supply_pressure.*finite"),
    ("valve_tau", Range(0.01, float("inf")), "valve_tau.*finite"),
    ("coulomb_friction", Range(-10.0, 400.0), "coulomb_friction.*>= 0"),
    ("leakage", Range(0.0, 1e-11, "loguniform"), "leakage.*log-uniform"),
    ("mass", Range(12.0, 20.0), "mass.*nominal.*outside"),
    ("mass", Range(7.0, 20.0, "normal"), "mass.*distribution"),
    ("piston_mass", Range(1.0, 2.0), "piston_mass.*not an EHAParams field"),
])
def test_bad_ranges_name_the_parameter(name, rg, match):
    with pytest.raises(ValueError, match=match):
        UncertaintyModel({**DEFAULT_RANGES, name: rg})
