"""One results schema: load_study gives the same DataFrame from samples.csv
and samples.h5 of the same study, ids that do not apply as pandas missing
values; it reads with analyze's checks and says what it drops; samples.h5
opens in xarray with named dimensions."""
import json
import os
import shutil

import numpy as np
import pandas as pd
import pytest

import driveby
from conftest import cli

# Two n, a random damage case, a track without profile: every optional
# column and id of samples.csv / samples.h5 appears, set and not.
STUDY = """[study]
seed = 3
samples = 4
[grid]
speeds_kmh = [144]
track_classes = ["none", "low"]
[[grid.damage]]
name = "healthy"
[[grid.damage]]
name = "drawn"
regions = [{ position = { distribution = "uniform", min = 15.0, max = 30.0 }, severity = { distribution = "uniform", min = 0.1, max = 0.3 } }]
[assessment]
crossings = [1, 2]
[variability]
speed_jitter_kmh = { distribution = "normal", sd = 1.0 }
[vehicle]
model = "car10"
cars = 1
[track]
model = "none"
"""


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    d = tmp_path_factory.mktemp("schema")
    (d / "s.toml").write_text(STUDY)
    driveby.run_study(d / "s.toml", d / "csv", threads=2, format="csv")
    cli("study", d / "s.toml", "--out", d / "h5", "--threads", 2, "--quiet", "--format", "hdf5")
    return d


def test_csv_and_hdf5_give_the_same_frame(pair):
    c = driveby.load_study(pair / "csv")
    h = driveby.load_study(pair / "h5")
    assert (pair / "h5" / "samples.h5").exists() and not (pair / "h5" / "samples.csv").exists()
    pd.testing.assert_frame_equal(c, h, check_exact=True)
    assert len(c) > 0 and "damage_severity" in c.columns and "feature" in c.columns
    # Ids that do not apply are missing, not 2^64 - 2 (HDF5) or NaN/object (CSV).
    for col in ("profile_sample", "ref_profile_sample", "damage_count"):
        assert str(c[col].dtype) == "UInt64", col
    # No track profile on a track of class "none": no profile ids there;
    # on "low" the baseline's shared profile, sample id 2^64 - 1 (a real id).
    none = (c["scenario_track_class"] == "none").to_numpy()
    for col in ("profile_sample", "ref_profile_sample", "profile_scenario"):
        assert c[col].isna().to_numpy().tolist() == none.tolist(), col
    assert (c.loc[~none, "profile_sample"] == 2**64 - 1).all()
    assert c["ok"].dtype == bool and c["frame"].dtype == np.int64 and c["di"].dtype == np.float64


def test_values_are_the_files_values(pair):
    # Independently of driveby's reader: pandas on the CSV, cell by cell.
    raw = pd.read_csv(pair / "csv" / "samples.csv", float_precision="round_trip", dtype=str, keep_default_na=False)
    s = driveby.load_study(pair / "csv", scenarios=False)
    assert list(s.columns) == list(raw.columns)
    np.testing.assert_array_equal(s["di"].to_numpy(), raw["di"].astype(float).to_numpy())
    for col in ("profile_sample", "damage_count"):
        expect = [pd.NA if x == "" else int(x) for x in raw[col]]
        got = list(s[col])
        assert [g is pd.NA for g in got] == [e is pd.NA for e in expect], col
        assert [int(g) for g in got if g is not pd.NA] == [e for e in expect if e is not pd.NA], col


def test_a_cut_last_csv_row_is_dropped_and_said(pair, tmp_path):
    d = tmp_path / "cut"
    shutil.copytree(pair / "csv", d)
    text = (d / "samples.csv").read_bytes()
    (d / "samples.csv").write_bytes(text[:-6])  # the last row loses its end: "0.1837" would read as 0.18
    full = driveby.load_study(pair / "csv", scenarios=False)
    with pytest.warns(RuntimeWarning, match="partial row|incomplete"):
        cut = driveby.load_study(d, scenarios=False)
    last = full.iloc[-1]
    # The whole last assessment is gone (its rows are incomplete), nothing else.
    key = ["scenario", "sample", "feature", "crossings"]
    gone = (full[key] == last[key]).all(axis=1)
    pd.testing.assert_frame_equal(cut, full[~gone].reset_index(drop=True), check_exact=True)
    assert cut.attrs["warnings"]


def test_hdf5_rows_past_rows_committed_are_dropped_and_said(pair, tmp_path):
    h5py = pytest.importorskip("h5py")
    d = tmp_path / "killed"
    shutil.copytree(pair / "h5", d)
    full = driveby.load_study(d, scenarios=False)
    frames = json.loads((d / "study.json").read_text())["frames"]
    with h5py.File(d / "samples.h5", "a") as f:
        f.attrs["rows_committed"] = np.uint64(int(f.attrs["rows_committed"]) - frames)
    with pytest.warns(RuntimeWarning, match="rows past rows_committed"):
        cut = driveby.load_study(d, scenarios=False)
    pd.testing.assert_frame_equal(cut, full.iloc[:-frames], check_exact=True)


def test_a_foreign_file_is_refused_like_analyze(pair, tmp_path):
    d = tmp_path / "bad"
    shutil.copytree(pair / "csv", d)
    lines = (d / "samples.csv").read_text().splitlines(keepends=True)
    lines[3] = lines[3].replace(",", ",x", 1)
    (d / "samples.csv").write_text("".join(lines))
    with pytest.raises(driveby.InputError, match="samples.csv:4"):
        driveby.load_study(d)
    with pytest.raises(driveby.InputError, match="samples.h5"):
        driveby.load_study(pair / "csv", source="h5")


def test_xarray_opens_samples_h5_with_named_dimensions(tmp_path):
    xr = pytest.importorskip("xarray")
    pytest.importorskip("h5netcdf")
    h5py = pytest.importorskip("h5py")
    from test_progress import TINY

    study = dict(TINY, output={"format": "hdf5", "features": True})
    driveby.run_study(study, tmp_path / "s", threads=2)
    path = tmp_path / "s" / "samples.h5"
    # Without phony_dims: every dataset has its dimensions named.
    samples = xr.open_dataset(path, engine="h5netcdf", group="samples")
    feats = xr.open_dataset(path, engine="h5netcdf", group="features")
    assert samples["di"].dims == ("row",) and samples.sizes["row"] == len(driveby.load_study(tmp_path / "s"))
    assert feats["mfcc"].dims == ("crossing", "frame", "coefficient")
    assert feats["sample"].dims == ("crossing",)
    with h5py.File(path, "r") as f:
        np.testing.assert_array_equal(feats["crossing"].to_numpy(), f["features/crossing"][:])
        np.testing.assert_array_equal(feats["mfcc"].to_numpy(), f["features/mfcc"][:])
        assert list(f["samples"]) == list(f.attrs["columns"])  # /samples: still one dataset per column
    np.testing.assert_array_equal(feats["frame"].to_numpy(), np.arange(feats.sizes["frame"]))
    # DI per (scenario, sample, frame) from the long table.
    di = driveby.load_study(tmp_path / "s").set_index(["scenario", "sample", "frame"])["di"].to_xarray()
    assert di.dims == ("scenario", "sample", "frame")
    np.testing.assert_array_equal(di.sel(scenario=0).to_numpy().ravel(), samples["di"].to_numpy()[:di[0].size])
