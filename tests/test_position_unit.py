"""Why the shipped data measures position in cm: Table 1's gains must suit the identified model."""

import numpy as np
import ehatools as eha
from ehatools import paper
from ehatools.loopalgebra import closed_loop_poles

DATA = eha.read_csv(__import__("pathlib").Path(__file__).resolve().parents[1] / "data" / "eha_multisine.csv")


def _model(scale):
    """ARX331 of the shipped data with the position expressed in cm * scale."""
    d = DATA[:1001]
    return eha.arx(eha.IOData(u=d.u, y=d.y * scale, Ts=d.Ts), 3, 3, 1)


def test_cm_gives_stable_well_damped_loops_over_table1():
    m = _model(1.0)
    for space in (paper.D, paper.D_LARGE):
        assert np.all(np.abs(closed_loop_poles(m, space.gains)) < 1)
    s = eha.sweep(m, paper.D_LARGE, reference="step")
    assert s.stable.all() and s["overshoot"].max() < 10.0


def test_mm_would_be_poorly_damped_and_m_too_slow_over_table1():
    mm = eha.sweep(_model(10.0), paper.D_LARGE, reference="step")
    m = eha.sweep(_model(0.01), paper.D_LARGE, reference="step")
    assert mm.stable.all() and mm["overshoot"].min() > 10.0          # mm: every loop overshoots by > 10 %
    assert np.isinf(m["rise_time"]).all()                            # m: no loop reaches 90 % within 10 s
