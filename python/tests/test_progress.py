"""run_study: dict configs (the CLI's reader and errors), format= and
device=, and the progress callback's cadence and contents."""
import json
import time

import pytest

import driveby
from conftest import cli, tiny_study

TINY = {
    "study": {"seed": 7, "samples": 5},
    "grid": {"speeds_kmh": [144], "track_classes": ["low"],
             "damage": [{"name": "healthy"}, {"name": "d25", "regions": [{"position": 22.5, "severity": 0.25}]}]},
    "variability": {"speed_jitter_kmh": {"distribution": "normal", "sd": 1.0},
                    "payload": {"distribution": "uniform", "min": 0.95, "max": 1.05}},
    "vehicle": {"model": "car10", "cars": 1},
    "track": {"model": "none"},
}


def test_a_dict_config_is_the_toml_file(tmp_path):
    # conftest.tiny_study() is the same study as TOML: the same bytes.
    (tmp_path / "s.toml").write_text(tiny_study())
    cli("study", tmp_path / "s.toml", "--out", tmp_path / "cli", "--threads", 2, "--quiet")
    driveby.run_study(TINY, tmp_path / "py", threads=2)
    for name in ("samples.csv", "scenarios.csv", "crossings.csv"):
        assert (tmp_path / "py" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes(), name
    a = json.loads((tmp_path / "py" / "study.json").read_text())
    b = json.loads((tmp_path / "cli" / "study.json").read_text())
    assert a["study_hash"] == b["study_hash"]


@pytest.mark.parametrize("change, match", [
    ({"study": {"seed": 7, "samples": 5, "sampels": 3}}, r"<dict>: .*study\.sampels"),
    ({"study": {"seed": 7, "samples": 0}}, r"<dict>: key 'study\.samples'.*\[1, 1000000000\]"),
    ({"study": {"seed": 7, "samples": "five"}}, r"<dict>: key 'study\.samples'"),
])
def test_dict_errors_are_the_cli_errors(tmp_path, change, match):
    bad = dict(TINY, **change)
    with pytest.raises(driveby.InputError, match=match):
        driveby.run_study(bad, tmp_path / "out")
    assert not (tmp_path / "out" / "study.json").exists()


def test_format_and_device(tmp_path):
    driveby.run_study(TINY, tmp_path / "h5", threads=2, format="hdf5")
    assert (tmp_path / "h5" / "samples.h5").exists() and not (tmp_path / "h5" / "samples.csv").exists()
    with pytest.raises(ValueError, match="format"):
        driveby.run_study(TINY, tmp_path / "x", format="parquet")
    with pytest.raises(ValueError, match="device"):
        driveby.run_study(TINY, tmp_path / "x", device="tpu")


def test_progress_at_start_every_interval_and_at_the_end(tmp_path):
    calls = []
    study = dict(TINY, study={"seed": 7, "samples": 60})

    def seen(p):
        calls.append(dict(p, at=time.monotonic()))

    start = time.monotonic()
    r = driveby.run_study(study, tmp_path / "out", threads=1, lanes=1, progress=seen, interval=0.1)
    wall = time.monotonic() - start
    assert r["complete"]
    first, last = calls[0], calls[-1]
    assert first["done"] == 0 and first["total"] == 120 and first["crossings_per_second"] is None
    assert last["final"] and last["done"] == last["total"] == 120 and last["eta"] == 0
    assert last["crossings_per_second"] > 0
    assert sum(c["final"] for c in calls) == 1
    # Between the first and the last call no gap much above the interval
    # (0.1 s; the machine is shared, so allow 0.5 s).
    gaps = [b["at"] - a["at"] for a, b in zip(calls, calls[1:])]
    assert wall < 1.0 or len(calls) >= 3, (wall, len(calls))
    assert max(gaps) < 0.5 + 0.1, gaps
    assert [c["done"] for c in calls] == sorted(c["done"] for c in calls)
    middle = [c for c in calls[1:-1] if c["done_this_run"] > 0]
    for c in middle:
        assert c["eta"] is not None and c["eta"] >= 0


def test_progress_tqdm(tmp_path, capsys):
    pytest.importorskip("tqdm")
    driveby.run_study(TINY, tmp_path / "out", threads=2, progress="tqdm")
    err = capsys.readouterr().err
    assert "10/10" in err, err
    with pytest.raises(ValueError, match="progress"):
        driveby.run_study(TINY, tmp_path / "x", progress="bar")
