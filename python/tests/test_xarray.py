"""samples.h5 as arrays: xarray (h5netcdf) opens the root group as
di[sample, assessment, frame] with the conditions of each sample, the frame
positions and each assessment's variant and n as coordinates, and /features
as mfcc[crossing, frame, coefficient] with each test crossing's conditions;
every value is checked against load_study (the long table) and
crossings.csv, read independently of the arrays. Also crossings.csv's
window columns (against the engine's own /features/window and the closed
form) and load_features (against h5py)."""
import json
import os
import shutil
import subprocess

import numpy as np
import pandas as pd
import pytest

import driveby
from conftest import BINARY, cli

xr = pytest.importorskip("xarray")
pytest.importorskip("h5netcdf")
h5py = pytest.importorskip("h5py")

# Two feature variants (one reads the bogie, with its own K), two n, a
# random damage case beside a fixed one and a healthy one, speed and
# payload drawn: every coordinate differs between samples.
STUDY = """[study]
seed = 5
samples = 3
[grid]
speeds_kmh = [144]
track_classes = ["none"]
[[grid.damage]]
name = "healthy"
[[grid.damage]]
name = "d25"
regions = [{ position = 22.5, severity = 0.25 }]
[[grid.damage]]
name = "drawn"
regions = [{ position = { distribution = "uniform", min = 15.0, max = 30.0 }, severity = { distribution = "uniform", min = 0.1, max = 0.3 } }]
[assessment]
crossings = [1, 2]
[variability]
speed_jitter_kmh = { distribution = "normal", sd = 1.0 }
payload = { distribution = "uniform", min = 0.95, max = 1.05 }
[[features]]
name = "body"
frames = 6
[[features]]
name = "bogie"
frames = 6
channel = "front_bogie_acc"
filters = 20
fmax = 30.0
fixed_window = 200
[vehicle]
model = "car10"
cars = 1
[track]
model = "none"
[output]
format = "hdf5"
features = true
chunk_rows = 7
"""


def run(d, env=None, resume=False):
    args = [BINARY, "study", str(d.parent / "s.toml"), "--out", str(d), "--threads", "2", "--quiet"]
    if resume:
        args.append("--resume")
    return subprocess.run(args, capture_output=True, text=True, env=env)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    base = tmp_path_factory.mktemp("xarray")
    (base / "s.toml").write_text(STUDY)
    cli("study", base / "s.toml", "--out", base / "full", "--threads", 2, "--quiet")
    return base


def expected_di(s, labels, n_samples, frames):
    """di[sample, assessment, frame] built from the long table."""
    out = np.full((n_samples, len(labels), frames), np.nan)
    g = (s["scenario"] * s.attrs["study"]["samples_per_scenario"] + s["sample"]).to_numpy()
    a = np.array([labels.index(f"{f}:n{n}") for f, n in zip(s["feature"], s["crossings"])])
    ok = s["frame"].to_numpy() >= 0
    out[g[ok], a[ok], s["frame"].to_numpy()[ok]] = s["di"].to_numpy()[ok]
    return out


def test_root_opens_as_di_over_sample_assessment_frame(study):
    path = study / "full" / "samples.h5"
    s = driveby.load_study(study / "full")
    meta = s.attrs["study"]
    ds = xr.open_dataset(path, engine="h5netcdf")
    S, F = meta["scenarios"] * meta["samples_per_scenario"], meta["frames"]
    labels = [f"{v}:n{n}" for v in ("body", "bogie") for n in (1, 2)]
    assert ds["di"].dims == ("sample", "assessment", "frame")
    assert ds["di"].shape == (S, 4, F)
    assert list(ds["assessment"].to_numpy()) == labels
    assert list(ds["feature"].to_numpy()) == ["body", "body", "bogie", "bogie"]
    assert list(ds["crossings"].to_numpy()) == [1, 2, 1, 2]
    np.testing.assert_array_equal(ds["sample"].to_numpy(), np.arange(S))
    for c in ("position", "speed_kmh", "payload", "ei_factor", "damage", "damage_severity", "damage_position",
              "scenario", "feature", "crossings", "ok"):
        assert c in ds["di"].coords, c
    # Every DI of the long table, in its place; nothing else.
    np.testing.assert_array_equal(ds["di"].to_numpy(), expected_di(s, labels, S, F))
    assert ds["ok"].to_numpy().all()
    # Per sample: the conditions of its rows (test crossing 0) and its scenario's damage.
    one = s.drop_duplicates(["scenario", "sample"]).reset_index(drop=True)
    assert len(one) == S
    np.testing.assert_array_equal(ds["scenario"].to_numpy(), one["scenario"].to_numpy())
    for c in ("speed_kmh", "payload", "ei_factor"):
        np.testing.assert_array_equal(ds[c].to_numpy(), one[c].to_numpy(), err_msg=c)
    assert list(ds["damage"].to_numpy()) == list(one["scenario_damage"])
    drawn = (one["scenario_damage"] == "drawn").to_numpy()
    np.testing.assert_array_equal(ds["damage_severity"].to_numpy()[drawn], one["damage_severity"].to_numpy()[drawn])
    np.testing.assert_array_equal(ds["damage_position"].to_numpy()[drawn], one["damage_position"].to_numpy()[drawn])
    fixed = ~drawn
    np.testing.assert_array_equal(ds["damage_severity"].to_numpy()[fixed], one["scenario_severity"].to_numpy()[fixed])
    np.testing.assert_array_equal(ds["damage_position"].to_numpy()[fixed], one["scenario_position"].to_numpy()[fixed])
    # Frame positions: samples.csv's `position`, in metres.
    first = s[(s["scenario"] == 0) & (s["sample"] == 0) & (s["feature"] == "body") & (s["crossings"] == 1)]
    np.testing.assert_array_equal(ds["position"].to_numpy(), first["position"].to_numpy())
    assert ds["position"].attrs["units"] == "m" and ds["speed_kmh"].attrs["units"] == "km/h"
    # What a user does with it: one assessment as di[sample, frame], grouped by damage.
    one_assessment = ds["di"].sel(assessment="bogie:n2")
    assert one_assessment.dims == ("sample", "frame")
    means = one_assessment.max("frame").groupby("damage").mean()
    assert set(means["damage"].to_numpy()) == {"healthy", "d25", "drawn"}


def test_features_carry_each_crossings_conditions(study):
    path = study / "full" / "samples.h5"
    feats = xr.open_dataset(path, engine="h5netcdf", group="features")
    assert feats["mfcc"].dims == ("crossing", "frame", "coefficient")
    assert feats["mfcc_bogie"].dims == ("crossing", "frame", "coefficient_bogie")
    for c in ("sample", "scenario", "speed_kmh", "payload", "ei_factor", "damage", "damage_severity"):
        assert c in feats["mfcc"].coords and c in feats["mfcc_bogie"].coords, c
    # crossings.csv (pandas, independently): the test crossing (scenario, sample, index) of each row.
    cr = pd.read_csv(study / "full" / "crossings.csv", float_precision="round_trip", keep_default_na=False)
    cr = cr[cr["role"] == "test"].reset_index(drop=True)
    samples = driveby.load_study(study / "full").attrs["study"]["samples_per_scenario"]
    g = cr["scenario"].astype(int) * samples + cr["sample"].astype(int)
    np.testing.assert_array_equal(feats["sample"].to_numpy(), g.to_numpy())
    np.testing.assert_array_equal(feats["crossing"].to_numpy(), cr["index"].to_numpy())
    for c in ("speed_kmh", "payload", "ei_factor"):
        np.testing.assert_array_equal(feats[c].to_numpy(), cr[c].to_numpy(), err_msg=c)
    np.testing.assert_array_equal(feats["scenario"].to_numpy(), cr["scenario"].astype(int).to_numpy())
    drawn = (cr["damage"] == 2).to_numpy()
    np.testing.assert_array_equal(feats["damage_severity"].to_numpy()[drawn],
                                  cr["damage_severity"].astype(float).to_numpy()[drawn])
    with h5py.File(path, "r") as f:
        np.testing.assert_array_equal(feats["mfcc_bogie"].to_numpy(), f["features/mfcc_bogie"][:])


def test_an_interrupted_and_resumed_study_has_the_same_arrays(study):
    d = study / "resumed"
    env = dict(os.environ, DRIVEBY_STUDY_STOP_AFTER="4")
    r = run(d, env=env)
    assert r.returncode == 130, r.stderr
    r = run(d, resume=True)
    assert r.returncode == 0, r.stderr
    with h5py.File(study / "full" / "samples.h5", "r") as a, h5py.File(d / "samples.h5", "r") as b:
        names = [n for n in a if isinstance(a[n], h5py.Dataset)] + \
                ["features/" + n for n in a["features"]]
        assert "di" in names and "speed_kmh" in names and "features/speed_kmh" in names
        for n in names:
            x, y = a[n][()], b[n][()]
            assert x.shape == y.shape, n
            if x.dtype.kind == "f":
                np.testing.assert_array_equal(x, y, err_msg=n)
            else:
                assert (x == y).all(), n


def test_crossings_csv_records_each_crossings_window(study):
    d = study / "full"
    cr = pd.read_csv(d / "crossings.csv", float_precision="round_trip", keep_default_na=False)
    assert list(cr.columns[-2:]) == ["window", "window_bogie"]
    test = cr[cr["role"] == "test"].reset_index(drop=True)
    with h5py.File(d / "samples.h5", "r") as f:
        # The windows the engine framed each test crossing's record with.
        np.testing.assert_array_equal(test["window"].to_numpy(), f["features/window"][:])
        np.testing.assert_array_equal(test["window_bogie"].to_numpy(), f["features/window_bogie"][:])
    assert (cr["window_bogie"] == 200).all()  # fixed_window: the same at every speed
    # The paper's window, round(hop x 64/30) with hop = (L / v) / (F - 1) x fs, steps with the drawn speed.
    meta = driveby.load_study(d).attrs["study"]
    span = meta["study"]["bridge"]["span"]
    fs = 1.0 / meta["study"]["study"]["dt"]
    hop = span / (cr["speed_kmh"].to_numpy() / 3.6) / (meta["frames"] - 1) * fs
    assert np.all(np.abs(cr["window"].to_numpy() - hop * 64.0 / 30.0) <= 0.5 + 1e-6)
    assert test["window"].nunique() > 3


def test_load_features_gives_each_variants_mfcc_with_the_crossing_ids(study, tmp_path):
    d = study / "full"
    body = driveby.load_features(d)
    bogie = driveby.load_features(d, variant="bogie")
    cr = pd.read_csv(d / "crossings.csv", float_precision="round_trip", keep_default_na=False)
    test = cr[cr["role"] == "test"].reset_index(drop=True)
    with h5py.File(d / "samples.h5", "r") as f:
        np.testing.assert_array_equal(body.to_numpy(), f["features/mfcc"][:])
        np.testing.assert_array_equal(bogie.to_numpy(), f["features/mfcc_bogie"][:])
        np.testing.assert_array_equal(bogie["window"].to_numpy(), f["features/window_bogie"][:])
        np.testing.assert_array_equal(body["position"].to_numpy(), f["position"][:])
    assert body.dims == ("crossing", "frame", "coefficient") and body.name == "mfcc"
    assert bogie.sizes["coefficient"] == 18 and bogie.attrs["feature"] == "bogie"
    for c in ("scenario", "sample", "index"):
        np.testing.assert_array_equal(bogie[c].to_numpy(), test[c].astype(int).to_numpy(), err_msg=c)
    np.testing.assert_array_equal(body["speed_kmh"].to_numpy(), test["speed_kmh"].to_numpy())
    np.testing.assert_array_equal(body["window"].to_numpy(), test["window"].to_numpy())
    with pytest.raises(ValueError, match="body.*bogie"):
        driveby.load_features(d, variant="car3")
    # Only what samples_committed covers; a foreign study.json is refused.
    cut = tmp_path / "cut"
    shutil.copytree(d, cut)
    with h5py.File(cut / "samples.h5", "a") as f:
        f.attrs["samples_committed"] = np.uint64(2)
    assert driveby.load_features(cut).sizes["crossing"] == 2 * 2
    meta = json.loads((cut / "study.json").read_text())
    meta["study_hash"] = "0000000000000000"
    (cut / "study.json").write_text(json.dumps(meta))
    with pytest.raises(driveby.InputError, match="study_hash"):
        driveby.load_features(cut)
