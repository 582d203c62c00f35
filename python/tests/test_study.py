"""driveby.run_study / load_study / analyze against `driveby study` /
`driveby analyze`, and Ctrl-C."""
import json
import os
import signal
import textwrap
import threading
import time

import numpy as np
import pandas as pd
import pytest

import driveby
from conftest import cli, python_subprocess, tiny_study


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """The tiny study run by the CLI and by the module, once for the file."""
    d = tmp_path_factory.mktemp("study")
    cfg = d / "s.toml"
    cfg.write_text(tiny_study())
    cli("study", cfg, "--out", d / "cli", "--threads", 2, "--quiet")
    calls = []
    summary = driveby.run_study(cfg, d / "py", threads=2, progress=lambda p: calls.append(dict(p)))
    return d, cfg, summary, calls


def test_run_study_equals_the_cli_byte_for_byte(study):
    d, _, summary, calls = study
    for name in ("samples.csv", "scenarios.csv", "crossings.csv"):
        assert (d / "py" / name).read_bytes() == (d / "cli" / name).read_bytes(), name
    meta = json.loads((d / "py" / "study.json").read_text())
    assert meta["status"] == "complete"
    assert meta["study_hash"] == json.loads((d / "cli" / "study.json").read_text())["study_hash"]
    assert summary["complete"] and summary["committed"] == 10
    # The hook ran (on a worker thread, with the GIL taken for it alone).
    assert calls and calls[-1]["done"] == calls[-1]["total"] == 10
    assert [c["done"] for c in calls] == sorted(c["done"] for c in calls)


def test_run_study_releases_the_gil(tmp_path):
    # Python threads keep running while the study computes: the main thread
    # below never waits long for the GIL (held, it would wait the whole run).
    cfg = tmp_path / "s.toml"
    # 160 samples: 10 ran in 0.44 s on an idle machine, too short to tell,
    # and since the lane kernel's scratch sits on a huge page 40 ran in
    # 0.45-0.55 s, at the edge of the run > 0.5 s below (2026-12-18).
    cfg.write_text(tiny_study(samples=160))
    t = threading.Thread(target=driveby.run_study, args=(cfg, tmp_path / "out"), kwargs={"threads": 1})
    start = time.monotonic()
    t.start()
    last, gap = start, 0.0
    while t.is_alive():
        now = time.monotonic()
        gap, last = max(gap, now - last), now
    t.join()
    run = time.monotonic() - start
    assert json.loads((tmp_path / "out" / "study.json").read_text())["status"] == "complete"
    assert run > 0.5, "the study must run long enough to tell"
    assert gap < 0.25 * run, f"the main thread waited {gap:.2f} s of a {run:.2f} s run"


def test_run_study_bad_input(tmp_path, study):
    _, cfg, _, _ = study
    bad = tmp_path / "bad.toml"
    bad.write_text(tiny_study().replace("samples = 5", "samples = 0"))
    with pytest.raises(driveby.InputError, match=r"'study\.samples'"):
        driveby.run_study(bad, tmp_path / "out")
    assert not (tmp_path / "out").exists()
    with pytest.raises(TypeError, match="threads"):
        driveby.run_study(cfg, tmp_path / "o2", threads="2")
    with pytest.raises(TypeError, match="progress"):
        driveby.run_study(cfg, tmp_path / "o3", progress=3)


def test_progress_exception_is_raised_after_the_run(tmp_path, study):
    _, cfg, _, _ = study

    def boom(p):
        raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        driveby.run_study(cfg, tmp_path / "out", threads=1, progress=boom)
    # The run itself finished and is whole.
    assert json.loads((tmp_path / "out" / "study.json").read_text())["status"] == "complete"


def test_ctrl_c_stops_the_study_cleanly_and_it_resumes(tmp_path):
    cfg = tmp_path / "long.toml"
    cfg.write_text(tiny_study(samples=40))
    out = tmp_path / "cut"
    code = textwrap.dedent(f"""
        import sys, driveby
        def seen(p):
            print("progress", p["done"], flush=True)
        try:
            driveby.run_study({str(cfg)!r}, {str(out)!r}, threads=1, lanes=1, progress=seen)
        except KeyboardInterrupt as e:
            print("KeyboardInterrupt:", e, flush=True)
            # A second study in the same process is not stopped by the first one's signal.
            second = driveby.run_study({str(cfg)!r}, {str(out) + "_2"!r}, threads=1, quiet=True)
            print("second run complete:", second["complete"], flush=True)
            sys.exit(3)
        print("complete", flush=True)
    """)
    p = python_subprocess(code)
    first = p.stdout.readline()
    assert first.startswith("progress"), first + p.stderr.read()
    # The first call comes at the start (done 0); interrupt once samples are in.
    while first.startswith("progress") and int(first.split()[1]) == 0:
        first = p.stdout.readline()
    assert first.startswith("progress"), first + p.stderr.read()
    p.send_signal(signal.SIGINT)
    rest, err = p.communicate(timeout=120)
    assert p.returncode == 3, rest + err
    assert "KeyboardInterrupt:" in rest and "resume=True" in rest, rest
    assert "second run complete: True" in rest, rest
    meta = json.loads((out / "study.json").read_text())
    assert meta["status"] == "interrupted"
    # Whole samples only, in order; resuming gives the uninterrupted file.
    rows = (out / "samples.csv").read_text()
    assert rows.endswith("\n")
    done = len({tuple(r.split(",")[:2]) for r in rows.splitlines()[1:]})
    assert 0 < done < 80
    driveby.run_study(cfg, out, threads=2, resume=True)
    cli("study", cfg, "--out", tmp_path / "full", "--threads", 2, "--quiet")
    assert (out / "samples.csv").read_bytes() == (tmp_path / "full" / "samples.csv").read_bytes()


def test_stop_after_hook_raises_keyboard_interrupt(tmp_path, study, monkeypatch):
    _, cfg, _, _ = study
    monkeypatch.setenv("DRIVEBY_STUDY_STOP_AFTER", "3")
    with pytest.raises(KeyboardInterrupt, match="resume=True"):
        driveby.run_study(cfg, tmp_path / "cut", threads=1)
    monkeypatch.delenv("DRIVEBY_STUDY_STOP_AFTER")
    driveby.run_study(cfg, tmp_path / "cut", resume=True)


def test_load_study_csv(study):
    d, _, _, _ = study
    s = driveby.load_study(d / "py")
    raw = pd.read_csv(d / "py" / "samples.csv", float_precision="round_trip")
    assert list(s.columns[:len(raw.columns)]) == list(raw.columns)
    # The same values; the dtypes are load_study's one schema (docs/python.md:
    # reals float64 even where every value is integral, ok bool).
    for c in raw.columns:
        if str(s[c].dtype) == "UInt64":  # ids: every one set in this study
            assert [int(v) for v in s[c]] == [int(v) for v in raw[c]], c
        else:
            pd.testing.assert_series_equal(s[c], raw[c], check_exact=True, check_dtype=False)
    assert s["ei_factor"].dtype == np.float64 and s["ok"].dtype == bool
    assert set(s["scenario_damage"]) == {"healthy", "d25"}
    assert s.attrs["study"]["status"] == "complete"
    assert len(s.attrs["scenarios"]) == 2
    bare = driveby.load_study(d / "py", scenarios=False)
    assert list(bare.columns) == list(raw.columns)
    # analyze's message: the same reader.
    with pytest.raises(driveby.InputError, match="not a study's output directory"):
        driveby.load_study(d)


def test_load_study_h5(tmp_path, study):
    # A study written as samples.h5 loads as the same DataFrame as its CSV
    # (load_study reads both with analyze's reader: one schema).
    d, cfg, _, _ = study
    driveby.run_study(cfg, tmp_path / "h5study", threads=2, format="hdf5")
    assert (tmp_path / "h5study" / "samples.h5").exists()
    s = driveby.load_study(tmp_path / "h5study", scenarios=False)
    pd.testing.assert_frame_equal(s, driveby.load_study(d / "py", scenarios=False), check_exact=True)
    assert "scenario_damage" in driveby.load_study(tmp_path / "h5study").columns
    with pytest.raises(driveby.InputError, match="samples.h5"):
        driveby.load_study(d / "py", source="h5")


def test_analyze_writes_where_the_cli_does(tmp_path, study):
    # Without out= the tables go to the command's default folder,
    # DIR/analysis/<summary>-<score>/, named in the summary; another summary
    # rule gets its own folder and leaves the first one alone.
    d, _, _, _ = study
    import shutil
    s = tmp_path / "s"
    shutil.copytree(d / "py", s)
    res = driveby.analyze(s, bootstrap=0)
    assert res["out"] == str(s / "analysis" / "max-di")
    assert f"wrote {res['out']}/{{roc,auc," in res["summary"]
    first = (s / "analysis" / "max-di" / "report.json").read_bytes()
    assert json.loads(first) == res["report"]
    other = driveby.analyze(s, bootstrap=0, summary="mean", pod_link="probit")
    assert other["out"] == str(s / "analysis" / "mean-di")
    assert other["report"]["inputs"]["pod_link"] == "probit"
    assert (s / "analysis" / "max-di" / "report.json").read_bytes() == first
    c = tmp_path / "c"
    shutil.copytree(d / "py", c)
    out = cli("analyze", c, "--no-figures", "--bootstrap", 0).stdout
    assert f"wrote {c / 'analysis' / 'max-di'}/{{roc,auc," in out
    assert (c / "analysis" / "max-di" / "auc.csv").read_bytes() == (s / "analysis" / "max-di" / "auc.csv").read_bytes()


def test_analyze_equals_the_cli(tmp_path, study):
    d, _, _, _ = study
    r = cli("analyze", d / "py", "--out", tmp_path / "cli", "--no-figures", "--bootstrap", 200)
    res = driveby.analyze(d / "py", bootstrap=200, out=tmp_path / "py")
    report = json.loads((tmp_path / "cli" / "report.json").read_text())
    tables = [f for f in report["outputs"] if f.endswith(".csv")]
    assert "roc.csv" in tables and "auc.csv" in tables
    for name in tables:
        expected = pd.read_csv(tmp_path / "cli" / name, float_precision="round_trip")
        pd.testing.assert_frame_equal(res[name[:-4]], expected, check_exact=True)
        assert (tmp_path / "py" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes(), name
    assert res["report"] == report
    assert (tmp_path / "py" / "report.json").read_bytes() == (tmp_path / "cli" / "report.json").read_bytes()
    assert res["summary"].replace(str(tmp_path / "py"), "OUT") == r.stdout.replace(str(tmp_path / "cli"), "OUT")
    with pytest.raises(driveby.InputError, match="--far"):
        driveby.analyze(d / "py", far=2.0)
    with pytest.raises(TypeError, match="far"):
        driveby.analyze(d / "py", far="0.01")
