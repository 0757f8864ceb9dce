"""Tests for ehatools.iodata: validation, CSV reading, slicing, detrending."""

import hashlib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ehatools.iodata import IOData, read_csv, parse_column_name

DATA = Path(__file__).resolve().parents[1] / "data"

CSV = """# experiment: multisine
# seed: 7
# note: amplitude 1 V
time [s],u [V],y [cm],r [cm]
0.00,0.10,0.000,1.0
0.05,0.20,0.010,1.0
0.10,-0.30,0.030,2.0
0.15,0.40,0.020,2.0
0.20,0.50,0.060,3.0
"""


def write(tmp_path, text, name="d.csv"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def digest(p):
    return hashlib.sha256(p.read_bytes()).hexdigest()


# ------------------------------------------------------------------ construction
def test_constructor_basic():
    d = IOData([1, 2, 3], [4, 5, 6], 0.1, t0=1.0, input_unit="V", output_unit="cm")
    assert len(d) == d.N == 3
    np.testing.assert_allclose(d.t, [1.0, 1.1, 1.2], rtol=0, atol=1e-15)
    assert d.u.dtype == float and not d.u.flags.writeable


def test_nan_row_named():
    with pytest.raises(ValueError, match=r"column 'y': row 2 is not finite"):
        IOData([1, 2, 3, 4], [1, 2, np.nan, 4], 0.1)
    with pytest.raises(ValueError, match=r"column 'u': row 0 .*inf"):
        IOData([np.inf, 2, 3], [1, 2, 3], 0.1)


def test_unequal_lengths():
    with pytest.raises(ValueError, match="3 samples .* 4"):
        IOData([1, 2, 3], [1, 2, 3, 4], 0.1)


@pytest.mark.parametrize("Ts", [0, -0.1, np.nan, np.inf, "abc"])
def test_bad_ts(Ts):
    with pytest.raises(ValueError, match="Ts"):
        IOData([1, 2], [1, 2], Ts)


def test_too_few_samples():
    with pytest.raises(ValueError, match="at least 2 samples"):
        IOData([1.0], [1.0], 0.1)


def test_not_1d():
    with pytest.raises(ValueError, match="1-D"):
        IOData(np.ones((3, 2)), np.ones(3), 0.1)


# ------------------------------------------------------------------ slicing / detrend
def test_slicing_paper_split():
    u = np.arange(2000.0)
    d = IOData(u, 2 * u, 0.05, extra={"r": 3 * u})
    est, val = d[:1001], d[1000:]
    assert est.N == 1001 and val.N == 1000
    assert est.u[-1] == val.u[0] == 1000.0            # sample 1001 (1-based) is in both
    np.testing.assert_allclose(val.t, d.t[1000:], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(val.extra["r"], 3 * u[1000:])
    with pytest.raises(ValueError, match="step"):
        d[::2]
    with pytest.raises(TypeError):
        d[3]
    with pytest.raises(ValueError, match="at least 2"):
        d[5:6]


def test_detrend_offsets():
    rng = np.random.default_rng(0)
    u, y = rng.normal(3, 1, 50), rng.normal(-2, 1, 50)
    d = IOData(u, y, 0.1)
    z = d.detrend()
    assert abs(z.u.mean()) < 1e-14 and abs(z.y.mean()) < 1e-14
    assert z.u_offset == pytest.approx(u.mean(), rel=1e-15)
    assert z.y_offset == pytest.approx(y.mean(), rel=1e-15)
    np.testing.assert_allclose(z.u + z.u_offset, u, rtol=1e-14)
    assert d.u_offset == 0.0 and d.u is not z.u       # original untouched


def test_parse_column_name():
    assert parse_column_name("time [s]") == ("time", "s")
    assert parse_column_name(" Y[cm] ") == ("Y", "cm")
    assert parse_column_name("u") == ("u", "")


# ------------------------------------------------------------------ CSV
def test_read_csv_full_format(tmp_path):
    p = write(tmp_path, CSV)
    h = digest(p)
    d = read_csv(p)
    assert digest(p) == h                              # file byte-identical
    assert d.N == 5 and d.Ts == pytest.approx(0.05, rel=1e-12) and d.t0 == 0.0
    assert (d.input_unit, d.output_unit, d.time_unit) == ("V", "cm", "s")
    assert d.meta == {"experiment": "multisine", "seed": "7", "note": "amplitude 1 V"}
    np.testing.assert_array_equal(d.u, [0.1, 0.2, -0.3, 0.4, 0.5])
    np.testing.assert_array_equal(d.extra["r"], [1, 1, 2, 2, 3])
    assert d.extra_units["r"] == "cm"
    np.testing.assert_array_equal(d[1:3].extra["r"], [1, 2])


def test_read_csv_case_insensitive_and_names(tmp_path):
    p = write(tmp_path, "Time [s],Valve [V],Pos [mm]\n0,1,2\n0.1,2,3\n0.2,3,5\n")
    d = read_csv(p, input="valve", output="POS")
    assert d.input_name == "Valve" and d.output_unit == "mm"
    assert d.Ts == pytest.approx(0.1)


def test_read_csv_without_time(tmp_path):
    p = write(tmp_path, "u,y\n1,2\n3,4\n5,6\n")
    with pytest.raises(ValueError, match="give Ts"):
        read_csv(p)
    d = read_csv(p, Ts=0.08)
    assert d.Ts == 0.08 and d.extra == {}


def test_read_csv_uneven_sampling_row(tmp_path):
    text = "time,u,y\n0.0,1,1\n0.1,2,2\n0.2,1,3\n0.35,2,4\n0.45,1,5\n"
    p = write(tmp_path, text)
    with pytest.raises(ValueError, match=r"row 3 has step dt = 0\.15"):
        read_csv(p)


def test_read_csv_decreasing_time(tmp_path):
    p = write(tmp_path, "time,u,y\n0.3,1,1\n0.2,2,2\n0.1,1,3\n")
    with pytest.raises(ValueError, match="not increasing"):
        read_csv(p)


def test_read_csv_ts_inconsistent(tmp_path):
    p = write(tmp_path, "time,u,y\n0,1,1\n0.1,2,2\n0.2,1,3\n")
    with pytest.raises(ValueError, match="Ts = 0.05 given"):
        read_csv(p, Ts=0.05)
    assert read_csv(p, Ts=0.1).Ts == pytest.approx(0.1)


def test_read_csv_missing_column_lists_found(tmp_path):
    p = write(tmp_path, "time [s],v [V],y [cm]\n0,1,1\n0.1,2,2\n")
    with pytest.raises(ValueError, match=r"column 'u' not found; columns found: \['time \[s\]', 'v \[V\]', 'y \[cm\]'\]"):
        read_csv(p)


def test_read_csv_non_numeric_cell(tmp_path):
    p = write(tmp_path, "# a: b\ntime,u,y\n0,1,1\n0.1,abc,2\n0.2,1,3\n")
    h = digest(p)
    with pytest.raises(ValueError, match=r"column 'u': row 1 is not numeric \('abc'\) \(file line 4\)"):
        read_csv(p)
    assert digest(p) == h


def test_read_csv_empty_cell_is_reported(tmp_path):
    p = write(tmp_path, "time,u,y\n0,1,1\n0.1,2,\n0.2,1,3\n")
    with pytest.raises(ValueError, match=r"column 'y': row 1 is not finite"):
        read_csv(p)


@pytest.mark.parametrize("text", ["", "# only: comment\n", "\n\n"])
def test_read_csv_empty_file(tmp_path, text):
    with pytest.raises(ValueError, match="empty file"):
        read_csv(write(tmp_path, text))


def test_read_csv_header_only(tmp_path):
    with pytest.raises(ValueError, match="at least 2"):
        read_csv(write(tmp_path, "time,u,y\n"))


def test_read_csv_ragged_row(tmp_path):
    with pytest.raises(ValueError, match="malformed CSV"):
        read_csv(write(tmp_path, "time,u,y\n0,1,1\n0.1,2,2,9,9\n0.2,1,3\n"))


def test_duplicate_column_names():
    df = pd.DataFrame([[1, 2, 3], [4, 5, 6]], columns=["u [V]", "U [mV]", "y"])
    with pytest.raises(ValueError, match="appears twice"):
        IOData.from_frame(df, Ts=0.1)


def test_roundtrip_with_pandas_writer(tmp_path):
    """A file written by pandas with 0.05-s float times reads back uniformly sampled."""
    rng = np.random.default_rng(1)
    n = 2000
    df = pd.DataFrame({"time [s]": 0.05 * np.arange(n), "u [V]": rng.normal(size=n),
                       "y [cm]": rng.normal(size=n)})
    p = tmp_path / "w.csv"
    with p.open("w") as f:
        f.write("# source: test\n")
        df.to_csv(f, index=False)
    d = read_csv(p)
    assert d.N == n and d.Ts == pytest.approx(0.05, rel=1e-12)
    np.testing.assert_array_equal(d.y, df["y [cm]"].to_numpy())


def test_dryer_file_loads():
    raw = np.loadtxt(DATA / "dryer.dat")
    d = IOData(raw[:, 0], raw[:, 1], 0.08)
    assert d.N == 1000


# ------------------------------------------------------------------ real files
DATA = Path(__file__).resolve().parents[1] / "data"


def test_read_hanging_load_by_column_index():
    """data/HangingLoad.csv has no header: t [s], reference, position, valve command; Ts = 0.02 s."""
    raw = np.loadtxt(DATA / "HangingLoad.csv", delimiter=",")
    d = read_csv(DATA / "HangingLoad.csv", time=0, input=3, output=2)
    assert d.Ts == pytest.approx(0.02, rel=1e-9) and d.N == raw.shape[0]
    np.testing.assert_array_equal(d.u, raw[:, 3])
    np.testing.assert_array_equal(d.y, raw[:, 2])
    assert (d.input_name, d.output_name) == ("u", "y")
    np.testing.assert_array_equal(d.extra["column 1"], raw[:, 1])          # the reference is kept
    assert read_csv(DATA / "HangingLoad.csv", time=0, input=3, output=2, header=None).N == d.N


def test_headerless_with_names(tmp_path):
    p = write(tmp_path, "0,1,5,9\n0.1,2,6,8\n0.2,3,7,7\n")
    d = read_csv(p, names=["time [s]", "r [cm]", "y [cm]", "u [V]"])
    assert d.output_unit == "cm" and d.extra_units == {"r": "cm"}
    np.testing.assert_array_equal(d.extra["r"], [1, 2, 3])


def test_column_index_out_of_range_names_index_and_count(tmp_path):
    p = write(tmp_path, "0,1,5,9\n0.1,2,6,8\n0.2,3,7,7\n")
    with pytest.raises(ValueError, match=r"input=4: column index out of range; the data have 4 columns \(indices 0\.\.3\)"):
        read_csv(p, time=0, input=4, output=2)


def test_index_mapping_with_a_header_keeps_the_names(tmp_path):
    p = write(tmp_path, "t [s],cmd [V],pos [mm]\n0,1,5\n0.1,2,6\n0.2,3,7\n")
    d = read_csv(p, time=0, input=1, output=2)
    assert (d.input_name, d.input_unit, d.output_name, d.output_unit) == ("cmd", "V", "pos", "mm")


def test_headerless_error_line_numbers(tmp_path):
    p = write(tmp_path, "# a: b\n0,1,5\n0.1,x,6\n0.2,3,7\n")
    with pytest.raises(ValueError, match=r"row 1 is not numeric \('x'\) \(file line 3\)"):
        read_csv(p, time=0, input=1, output=2, header=None)


def test_decimal_comma_bad_cell_names_row_and_file_line(tmp_path):
    p = write(tmp_path, "time;u;y\n0;1,5;2\n0,1;x;3\n0,2;3;4\n")
    with pytest.raises(ValueError, match=r"d\.csv: column 'u': row 1 is not numeric \('x'\) \(file line 3\)"):
        read_csv(p, sep=";", decimal=",")


def test_whitespace_separated_headerless(tmp_path):
    p = write(tmp_path, "0 1 2\n0.1 2 3\n0.2 3 4\n")
    d = read_csv(p, sep=r"\s+", time=0, input=1, output=2)
    assert d.N == 3 and d.Ts == pytest.approx(0.1)
