"""Tests of ehatools.experiment and the shipped data/eha_multisine.csv."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ehatools.params import EHAParams
from ehatools.experiment import SIDECAR_ONLY_FIELDS, MultisineDesign, main, multisine

DATA = Path(__file__).resolve().parents[1] / "data"
CSV, JSON = DATA / "eha_multisine.csv", DATA / "eha_multisine.json"


def _read():
    header = [ln for ln in CSV.read_text().splitlines() if ln.startswith("#")]
    meta = dict(ln[2:].split(": ", 1) for ln in header)
    return meta, pd.read_csv(CSV, comment="#")


def test_regeneration_is_byte_identical(tmp_path):
    out = tmp_path / "sub" / "eha.csv"
    assert main(["--out", str(out)]) == 0
    assert out.read_bytes() == CSV.read_bytes()
    assert out.with_suffix(".json").read_bytes() == JSON.read_bytes()


def test_refuses_to_overwrite_without_force(tmp_path, capsys):
    out = tmp_path / "eha.csv"
    out.write_text("keep me\n")
    assert main(["--out", str(out)]) == 2
    assert out.read_text() == "keep me\n"
    assert "--force" in capsys.readouterr().err


def test_default_output_is_not_data():
    from ehatools.experiment import _parser
    args = _parser().parse_args([])
    assert Path(args.out) == Path("build/eha_multisine.csv") and not args.force
    assert not args.maintainer_overwrite_data


def test_documented_command_writes_build_not_data():
    from ehatools.experiment import REGENERATE, _parser
    assert REGENERATE == "python -m ehatools.experiment --out build/eha_multisine.csv"
    assert "--force" not in REGENERATE and "data/" not in REGENERATE
    meta, _ = _read()
    assert meta["regenerate"] == REGENERATE and json.loads(JSON.read_text())["regenerate"] == REGENERATE
    args = _parser().parse_args(REGENERATE.split()[3:])
    assert Path(args.out) == Path("build/eha_multisine.csv") and not args.maintainer_overwrite_data


@pytest.mark.parametrize("extra", [[], ["--force"]])
def test_refuses_to_write_into_data_without_maintainer_flag(extra, capsys):
    before = CSV.read_bytes(), JSON.read_bytes()
    for target in (CSV, DATA / "new.csv", DATA / ".." / "data" / "eha_multisine.csv"):
        assert main(["--out", str(target)] + extra) == 2
        assert "--maintainer-overwrite-data" in capsys.readouterr().err
    assert (CSV.read_bytes(), JSON.read_bytes()) == before
    assert not (DATA / "new.csv").exists() and not (DATA / "new.json").exists()


def test_write_experiment_refuses_data_folder():
    from ehatools.experiment import DATA_DIR, write_experiment
    assert DATA_DIR == DATA
    with pytest.raises(ValueError, match="maintainer_overwrite_data"):
        write_experiment(None, DATA / "eha_multisine.csv", force=True)  # checked before anything is formatted


def test_write_experiment_refuses_existing_json(tmp_path):
    from ehatools.experiment import write_experiment
    (tmp_path / "e.json").write_text("{}")
    with pytest.raises(FileExistsError, match="e.json"):
        write_experiment(None, tmp_path / "e.csv")           # checked before anything is formatted


def test_shipped_file_format_and_content():
    meta, df = _read()
    assert list(df.columns) == ["time [s]", "u [V]", "y [cm]", "r [cm]"]
    assert len(df) == 2000
    t = df["time [s]"].to_numpy()
    np.testing.assert_allclose(np.diff(t), 0.05, atol=1e-9)
    assert float(meta["Ts"]) == 0.05 and int(meta["seed"]) == 0
    assert "python -m ehatools.experiment" in meta["regenerate"]
    # every row uses the fixed format (2 decimals for time, 6 for the rest)
    rows = [ln for ln in CSV.read_text().splitlines() if not ln.startswith("#")][1:]
    assert all(len(c.split(".")[1]) == d for ln in rows for c, d in zip(ln.split(","), (2, 6, 6, 6)))
    # the piston stays well inside the 0..30 cm stroke, the command inside +-10 V
    y, u = df["y [cm]"].to_numpy(), df["u [V]"].to_numpy()
    assert y.min() > 3.0 and y.max() < 27.0
    assert np.abs(u).max() < 10.0
    # u is the DAC-quantised applied command, y the ADC-quantised measurement
    p = EHAParams()
    np.testing.assert_allclose(u / p.lsb, np.rint(u / p.lsb), atol=2e-3)
    lsb_cm = p.lsb * p.stroke / p.sensor_span * 100
    np.testing.assert_allclose(y / lsb_cm, np.rint(y / lsb_cm), atol=2e-3)
    # the loop law u = k_stab (r - y) holds up to the DAC resolution
    k = float(meta["k_stab_V_per_cm"])
    assert np.abs(u - k * (df["r [cm]"] - y)).max() <= p.lsb * 0.51 + 1e-6


def test_sidecar_has_all_parameters_with_units():
    md = json.loads(JSON.read_text())
    rows = EHAParams().table()
    assert set(md["params"]) == {r["name"] for r in rows}
    for r in rows:
        assert md["params"][r["name"]] == {"value": r["value"], "unit": r["unit"], "source": r["source"]}
    meta, _ = _read()
    for r in rows:
        if r["name"] in SIDECAR_ONLY_FIELDS:       # neutral on this rig: in the sidecar, not the CSV header
            assert f"param.{r['name']}" not in meta
            continue
        assert meta[f"param.{r['name']}"].startswith(repr(r["value"]) + f" [{r['unit']}]")
    assert md["integrator"] == "rk4" and "integrator" not in meta
    assert md["units"] == {"time": "s", "u": "V", "y": "cm", "r": "cm"}


def test_reference_is_the_documented_multisine():
    meta, df = _read()
    f = json.loads(meta["frequencies_Hz"])
    a = float(meta["amplitude_cm"])
    r = df["r [cm]"].to_numpy() - float(meta["operating_point_cm"])
    spec = np.abs(np.fft.rfft(r)) * 2 / r.size          # 100 s record: whole periods, no leakage
    freqs = np.fft.rfftfreq(r.size, 0.05)
    idx = np.rint(np.asarray(f) / (freqs[1] - freqs[0])).astype(int)
    np.testing.assert_allclose(spec[idx], a, rtol=1e-5)
    others = np.setdiff1d(np.arange(1, spec.size), idx)
    assert spec[others].max() < 1e-5                     # printed with 6 decimals


def test_multisine_phases_are_seeded():
    t = np.arange(100) * 0.05
    a, b = multisine(t, (0.1, 1.0), 1.0, seed=3), multisine(t, (0.1, 1.0), 1.0, seed=3)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, multisine(t, (0.1, 1.0), 1.0, seed=4))


@pytest.mark.parametrize("kw, name", [({"frequencies": (0.1, 20.0)}, "frequencies"),
                                      ({"amplitude": 0.0}, "amplitude"), ({"k_stab": -1.0}, "k_stab"),
                                      ({"n_samples": 1}, "n_samples")])
def test_bad_design_raises(kw, name):
    with pytest.raises(ValueError, match=name):
        MultisineDesign(**kw)
