"""driveby.plot: ax= in, ax out; formats by file name; `driveby analyze`'s
figures drawn by this very module; labels that say what is drawn."""
import json
import os

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import driveby  # noqa: E402
import driveby.plot as dp  # noqa: E402
import driveby.stats as ds  # noqa: E402
from conftest import BINARY, SOURCE_DIR, cli, tiny_study  # noqa: E402


def long_lines(ax):
    return [ln for ln in ax.get_lines() if len(ln.get_xdata()) > 2]


def test_functions_take_and_return_an_axes(tmp_path):
    sim = driveby.simulate({"simulation": {"duration": 0.05}, "vehicle": {"model": "moving_force", "speed_kmh": 144},
                            "track": {"model": "none"}, "bridge": {"span": 45, "mesh": 0.6}})
    fig, axes = plt.subplots(2, 3)
    rng = np.random.default_rng(1)
    h, d = rng.normal(1, 0.2, 50), rng.normal(1.4, 0.2, 50)
    calls = [
        lambda ax: dp.response(sim, ax=ax),
        lambda ax: dp.mfcc(rng.normal(size=(12, 5)), position=np.linspace(0, 45, 12), ax=ax),
        lambda ax: dp.di_span(np.linspace(0, 45, 12), rng.random((20, 12)), ax=ax),
        lambda ax: dp.di_distributions(h, {"d": d}, threshold=1.5, ax=ax),
        lambda ax: dp.roc(ds.roc(h, d, bootstrap=0), far=0.05, ax=ax),
        lambda ax: dp.pod(ds.pod_hit_miss(np.r_[h, d], np.r_[h, d] > 1.2), ax=ax, percent=False),
    ]
    for ax, call in zip(axes.flat, calls):
        assert call(ax) is ax
    for ext, magic in (("png", b"\x89PNG"), ("svg", b"<?xml"), ("pdf", b"%PDF")):
        p = dp.save(fig, tmp_path / ("f." + ext))
        assert open(p, "rb").read(5).startswith(magic), ext
    with pytest.raises(ValueError, match=r"\.png, \.svg or \.pdf"):
        dp.save(fig, tmp_path / "f.jpg")
    assert dp.roc(ds.roc(h, d, bootstrap=0)).figure is not fig  # no ax: a new figure


def test_the_command_runs_this_module(tmp_path):
    # The binary carries python/driveby/plot.py itself (one source).
    if not os.access(BINARY, os.X_OK):
        pytest.skip("no driveby binary")
    with open(os.path.join(SOURCE_DIR, "python", "driveby", "plot.py"), "rb") as f:
        src = f.read()
    assert src in open(BINARY, "rb").read()
    (tmp_path / "s.toml").write_text(tiny_study(samples=8))
    cli("study", tmp_path / "s.toml", "--out", tmp_path / "st", "--threads", 2, "--quiet")
    cli("analyze", tmp_path / "st", "--out", tmp_path / "a", "--bootstrap", 100)
    made = sorted(os.listdir(tmp_path / "a" / "figures"))
    assert made and all(f.endswith(".png") for f in made)
    mine = dp.analysis_figures(str(tmp_path / "a"), str(tmp_path / "svg"), format="svg")
    assert sorted(os.path.basename(p)[:-4] for p in mine) == [f[:-4] for f in made]
    # Python's analyze draws the same set.
    r = driveby.analyze(tmp_path / "st", bootstrap=100, out=tmp_path / "py", figures="pdf")
    assert sorted(os.path.basename(p)[:-4] for p in r["figures"]) == [f[:-4] for f in made]


def test_titles_name_the_score_and_summary(tmp_path):
    assert "zmax" in dp.score_axis({"summary": "zmax", "summary_axis": "max over frames"})
    assert dp.score_axis({"summary": "zmax", "summary_axis": "x"}).startswith("zmax")
    assert dp.score_axis({"summary": "max", "summary_axis": "max over frames", "score": "mahalanobis"}).startswith(
        "mahalanobis score")
    if not os.access(BINARY, os.X_OK):
        pytest.skip("no driveby binary")
    (tmp_path / "s.toml").write_text(tiny_study(samples=8))
    cli("study", tmp_path / "s.toml", "--out", tmp_path / "st", "--threads", 2, "--quiet")
    cli("analyze", tmp_path / "st", "--out", tmp_path / "a", "--bootstrap", 50, "--summary", "zmax", "--no-figures")
    matplotlib.rcParams["svg.fonttype"] = "none"  # text as text
    try:
        paths = dp.analysis_figures(str(tmp_path / "a"), format="svg")
    finally:
        matplotlib.rcParams["svg.fonttype"] = "path"
    roc_svg = open([p for p in paths if os.path.basename(p).startswith("roc_")][0]).read()
    assert "zmax" in roc_svg and "n = 8 crossings" not in roc_svg
    assert "feature default, n = 1 crossings" in roc_svg
    assert "n = 8 vs 8" in roc_svg  # assessments on each side of the ROC


def test_a_random_case_is_labelled_as_drawn():
    sc = {"healthy": False, "damage": "drawn", "severity": 0.3, "position": 22.5, "random": True}
    t = dp.scenario_title(sc)
    assert "drawn" in t and "22.5" not in t
    assert "at x = 22.5 m" in dp.scenario_title(dict(sc, random=False))


def test_one_severity_pod_is_not_a_curve_and_a90_beyond_the_data_is_not_drawn():
    curve = {"severity": np.linspace(0.05, 0.99, 50), "pod": np.linspace(0.1, 0.95, 50),
             "lower": np.linspace(0.0, 0.9, 50), "upper": np.linspace(0.2, 1.0, 50)}
    one = {"severity": [0.25], "hit_rate": [0.15], "wilson_lower": [0.07], "wilson_upper": [0.29]}
    ax = dp.pod(curve, data=one, status="ok", a90=25.7, a90_95=65800.0)
    assert not long_lines(ax)
    assert any("one severity" in t.get_text() for t in ax.texts)
    two = {"severity": [0.1, 0.25], "hit_rate": [0.1, 0.15], "wilson_lower": [0.03, 0.07],
           "wilson_upper": [0.3, 0.29]}
    ax = dp.pod(curve, data=two, status="ok", a90=25.7, a90_95=65800.0)
    assert long_lines(ax)  # the fitted curve
    vlines = [ln for ln in ax.get_lines() if len(set(ln.get_xdata())) == 1 and len(ln.get_xdata()) == 2]
    assert all(abs(ln.get_xdata()[0]) < 100 for ln in vlines)  # no line at 2,570 % or beyond
    notes = " ".join(t.get_text() for t in ax.texts)
    assert "a90 above the severities studied (10 %-25 %)" in notes, notes
    ax = dp.pod(curve, data=two, status="complete_separation", a90=0.2, a90_95=0.3)
    assert "no a90: complete separation" in " ".join(t.get_text() for t in ax.texts)


def test_densities_stay_within_the_support():
    h = np.array([0.01, 0.02, 0.05, 0.1, 0.2])
    x = np.linspace(-0.1, 0.4, 51)
    ax = dp.di_distributions(h, densities={"healthy": (x, np.exp(-x * x))})
    dens = [ln for ln in ax.get_lines() if "kernel density" in (ln.get_label() or "")]
    assert dens and min(dens[0].get_xdata()) >= 0
    z = np.array([-1.0, 0.5, 2.0])  # a score that takes negative values keeps them
    ax = dp.di_distributions(z, densities={"healthy": (x, np.exp(-x * x))})
    dens = [ln for ln in ax.get_lines() if "kernel density" in (ln.get_label() or "")]
    assert min(dens[0].get_xdata()) < 0


def test_condition_tail_from_its_csv(tmp_path):
    # score27's condition_tail.csv, written here by hand: the figure's bars
    # are its counts, its markers the bins' maxima, open ends drawn.
    rows = []
    edges = [None, -1.0, 0.0, 1.0, None]
    for i, (lo, hi) in enumerate(zip(edges, edges[1:])):
        rows.append({"feature": "default", "crossings": "1", "speed_kmh": "144", "track_class": "low",
                     "axis": "speed_offset_kmh", "bin_lo": "" if lo is None else str(lo),
                     "bin_hi": "" if hi is None else str(hi), "healthy": str(10 + i), "above_threshold": str(i % 2),
                     "threshold": "0.5", "median": "0.2", "max": str(0.3 + 0.2 * i)})
    ax = dp.condition_tail(rows)
    bars = [p.get_height() for p in ax.patches]
    assert bars == [10, 11, 12, 13, 0, 1, 0, 1]
    widths = {round(p.get_width(), 9) for p in ax.patches}
    assert widths == {0.9}  # open ends as wide as the closed bins
    with pytest.raises(ValueError, match="payload_offset"):
        dp.condition_tail(rows, "payload_offset")
    import csv
    (tmp_path / "condition_tail.csv").write_text(",".join(rows[0]) + "\n" + "".join(
        ",".join(r.values()) + "\n" for r in rows))
    w = dp._Writer(str(tmp_path), "png", False)
    dp._condition_tail_figures(dp.read_csv(str(tmp_path / "condition_tail.csv")), "DI, max over frames [-]", w)
    assert [os.path.basename(p) for p in w.written] == ["condition_tail_144kmh_low_default_n1.png"]
    # Nominal operation: every healthy assessment in one bin per axis; nothing drawn.
    (tmp_path / "one").mkdir()
    single = [dict(rows[1], axis=a) for a in ("speed_offset_kmh", "payload_offset")]
    w = dp._Writer(str(tmp_path / "one"), "png", False)
    dp._condition_tail_figures(single, "DI, max over frames [-]", w)
    assert w.written == []
