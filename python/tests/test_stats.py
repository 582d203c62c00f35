"""driveby.stats on arrays against what `driveby analyze` writes for the same
numbers (the same C++ code must give the same bits), and its input checks."""
import json
import math

import numpy as np
import pandas as pd
import pytest

import driveby
import driveby.stats as ds
from conftest import cli

STUDY = """[study]
seed = 11
samples = 14
[grid]
speeds_kmh = [144]
track_classes = ["none"]
[[grid.damage]]
name = "healthy"
[[grid.damage]]
name = "d30"
regions = [{ position = 22.5, severity = 0.30 }]
[[grid.damage]]
name = "d60"
regions = [{ position = 22.5, severity = 0.60 }]
[variability]
speed_jitter_kmh = { distribution = "normal", sd = 1.0 }
[vehicle]
model = "car10"
cars = 1
[track]
model = "none"
"""


@pytest.fixture(scope="module")
def analysed(tmp_path_factory):
    d = tmp_path_factory.mktemp("stats")
    (d / "s.toml").write_text(STUDY)
    cli("study", d / "s.toml", "--out", d / "study", "--threads", 2, "--quiet")
    cli("analyze", d / "study", "--out", d / "a", "--no-figures", "--bootstrap", 300, "--far", 0.05)
    tables = {n: pd.read_csv(d / "a" / (n + ".csv"), float_precision="round_trip")
              for n in ("assessments", "thresholds", "auc", "roc", "pod", "pod_curve")}
    report = json.loads((d / "a" / "report.json").read_text())
    return tables, report


def scores(tables, scenario):
    a = tables["assessments"]
    return a.loc[a.scenario == scenario, "di"].to_numpy()


def test_threshold_equals_thresholds_csv(analysed):
    tables, _ = analysed
    t = ds.threshold(scores(tables, 0), far=0.05)
    row = tables["thresholds"].iloc[0]
    assert t.value == row["threshold"] and t.source == row["source"]
    assert t.n == len(scores(tables, 0))
    # The empirical quantile by an independent computation (type 7).
    assert t.empirical_quantile == pytest.approx(np.quantile(scores(tables, 0), 0.95), rel=1e-14)
    assert t.far_status == row["far_status"]
    assert t.expected_far == row["expected_far"] and t.far_upper_bound == row["far_upper_bound"]
    # The distribution-free threshold by an independent order-statistic computation:
    # x_(k), k = ceil((n+1)(1-far)), alarm iff score > x_(k); its expected FAR
    # (n+1-k)/(n+1) <= far, and at most far of the healthy values lie above it.
    h = np.sort(scores(tables, 0))
    n = h.size
    k = int(np.ceil((n + 1) * (1 - 0.05) - 1e-12))
    e = ds.threshold(h, far=0.05, tail="empirical")
    if k <= n:
        assert e.source == "order_statistic" and e.far_status == "certified" and e.value == h[k - 1]
        assert e.expected_far == pytest.approx((n + 1 - k) / (n + 1), rel=1e-12) and e.expected_far <= 0.05
        assert np.mean(h > e.value) <= 0.05
    else:
        assert e.source == "sample_max" and e.far_status == "not_certified" and e.value == h[-1]
    # Too few values to certify 1 %: the true sample maximum, said to be uncertified.
    x40 = np.random.default_rng(3).random(40)
    few = ds.threshold(x40, far=0.01, tail="empirical")
    assert few.value == x40.max() and few.source == "sample_max" and few.far_status == "not_certified"
    assert few.expected_far == pytest.approx(1 / 41, rel=1e-12)
    assert few.far_upper_bound == pytest.approx(1 - 0.05 ** (1 / 40), rel=1e-9)  # Beta(1, n) quantile


def test_roc_equals_auc_and_roc_csv(analysed):
    tables, report = analysed
    h = scores(tables, 0)
    for s in (1, 2):
        r = ds.roc(h, scores(tables, s), far=0.05, bootstrap=300, seed=report["inputs"]["bootstrap_seed"], stream=s)
        row = tables["auc"].set_index("scenario").loc[s]
        for mine, col in ((r.auc, "auc"), (r.auc_lower, "delong_lower"), (r.auc_upper, "delong_upper"),
                          (r.bootstrap_lower, "bootstrap_lower"), (r.bootstrap_upper, "bootstrap_upper"),
                          (r.details["delong_se"], "delong_se"), (r.at_far["tpr"], "tpr_at_far")):
            assert mine == row[col], col
        pts = tables["roc"][tables["roc"].scenario == s]
        np.testing.assert_array_equal(r.curve["fpr"].to_numpy(), pts["fpr"].to_numpy())
        np.testing.assert_array_equal(r.curve["tpr"].to_numpy(), pts["tpr"].to_numpy())
        # AUC = P(damaged > healthy) + P(tie)/2, counted here independently.
        d = scores(tables, s)
        mw = np.mean((d[:, None] > h[None, :]) + 0.5 * (d[:, None] == h[None, :]))
        assert r.auc == pytest.approx(mw, abs=1e-15)


def test_pod_hit_miss_equals_pod_csv(analysed):
    tables, _ = analysed
    thr = tables["thresholds"].iloc[0]["threshold"]
    sev, di = [], []
    for s, a in ((1, 0.30), (2, 0.60)):
        v = scores(tables, s)
        sev += [a] * len(v)
        di += list(v)
    sev, di = np.array(sev), np.array(di)
    fit = ds.pod_hit_miss(sev, di > thr, curve_min=0.05, curve_max=min(0.99, 1.6))
    row = tables["pod"].iloc[0]
    assert fit.status == row["status"]
    assert np.isfinite(row["beta0"]) and 0 < row["n_hits"] < row["n"]  # a fit, not a status alone
    # The fit itself (a90's reporting columns are analyze's business).
    for key in ("beta0", "beta1", "log_likelihood"):
        if pd.isna(row[key]):
            assert fit.status != "ok" or np.isnan(fit.details[key]), key
        else:
            assert fit.details[key] == row[key], key
    assert int(row["n"]) == fit.details["n"] and int(row["n_hits"]) == fit.details["n_hits"]
    # ... and what analyze reports of a90 from it: the same status, the same
    # likelihood-ratio and Wald bounds where the data support them, none elsewhere.
    assert fit.a_p_status == row["a90_status"] and fit.a_p_conf_method == row["a90_95_method"]
    for mine, col in ((fit.a_p, "a90_fraction"), (fit.a_p_conf, "a90_95_fraction")):
        assert (mine is None) == pd.isna(row[col]), col
        if mine is not None:
            assert mine == row[col], col
    if not pd.isna(row["a90_95_wald_fraction"]):
        assert fit.details["a_p_conf_wald"] == row["a90_95_wald_fraction"]


def test_pod_hit_miss_recovers_a_known_logistic_curve():
    # 4000 draws from POD(a) = logistic((ln a - ln 0.1) / 0.2): a90 = 0.1 exp(0.2 ln 9).
    rng = np.random.default_rng(5)
    a = rng.uniform(0.02, 0.5, 4000)
    hit = rng.random(a.size) < 1 / (1 + np.exp(-(np.log(a) - np.log(0.1)) / 0.2))
    fit = ds.pod_hit_miss(a, hit)
    assert fit.status == "ok"
    true_a90 = 0.1 * np.exp(0.2 * np.log(9))
    assert fit.a_p == pytest.approx(true_a90, rel=0.05)
    assert fit.a_p_conf > fit.a_p
    probit = ds.pod_hit_miss(a, hit, link="probit")
    assert probit.details["link"] == "probit" and probit.a_p != fit.a_p
    cloglog = ds.pod_hit_miss(a, hit, link="cloglog")
    assert cloglog.details["link"] == "cloglog" and cloglog.a_p not in (fit.a_p, probit.a_p)
    assert fit.a_p_status == "ok" and fit.a_p_conf_method == "likelihood_ratio"
    # Both bounds lie above a90; the profile-likelihood one is not the Wald one.
    assert fit.details["a_p_conf_wald"] > fit.a_p and fit.a_p_conf != fit.details["a_p_conf_wald"]


def test_pod_statuses_and_ahat():
    a = np.array([0.1, 0.1, 0.2, 0.2, 0.3, 0.3])
    assert ds.pod_hit_miss(a, np.ones(6, bool)).status == "no_variation"
    assert ds.pod_hit_miss(a, a > 0.15).a_p is None  # separated: no a90 printed
    rng = np.random.default_rng(2)
    size = rng.uniform(0.05, 0.5, 200)
    resp = np.exp(0.5 + 1.5 * np.log(size) + rng.normal(0, 0.2, size.size))
    f = ds.pod_ahat(size, resp, decision=0.3)
    assert f.status == "ok"
    assert f.details["b1"] == pytest.approx(1.5, abs=0.1)
    # a90 from the fitted line: ln a90 = (ln dec - b0 + z90 tau) / b1.
    b0, b1, tau = f.details["b0"], f.details["b1"], f.details["tau"]
    assert f.a_p == pytest.approx(np.exp((np.log(0.3) - b0 + 1.2815515655446004 * tau) / b1), rel=1e-9)
    assert f.a_p_status == "ok" and f.a_p_conf_method == "wald" and size.min() < f.a_p < f.a_p_conf < size.max()
    # A decision the responses reach only far beyond the sizes studied: no a90,
    # the status and the model's POD at the largest size instead (as ahat.csv).
    far = ds.pod_ahat(size, resp, decision=50.0)
    assert far.status == "ok" and far.a_p is None and far.a_p_conf is None
    assert far.a_p_status == "a90_above_data"
    assert far.details["a_p"] > 2 * size.max()  # the fit's own value, kept in details
    z = (np.log(size.max()) - far.mu) / far.sigma
    assert far.details["pod_at_max"] == pytest.approx(0.5 * math.erfc(-z / math.sqrt(2)), abs=1e-12)


def test_proportion_interval_against_closed_forms():
    # Clopper-Pearson at k = 0: upper = 1 - (alpha/2)^(1/n); Wilson by its formula.
    p = ds.proportion_interval(0, 20)
    assert p.lower == 0 and p.upper == pytest.approx(1 - 0.025 ** (1 / 20), rel=1e-12)
    w = ds.proportion_interval(7, 20, method="wilson")
    z, n, ph = 1.959963984540054, 20, 7 / 20
    centre = (ph + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * np.sqrt(ph * (1 - ph) / n + z * z / (4 * n * n))
    assert (w.lower, w.upper) == pytest.approx((centre - half, centre + half), rel=1e-12)


def test_bad_input_raises_with_the_reason():
    with pytest.raises(ValueError, match=r"healthy\[1\] is nan"):
        ds.threshold([1.0, np.nan, 2.0])
    with pytest.raises(ValueError, match="1-D"):
        ds.roc(np.ones((2, 2)), [1.0])
    with pytest.raises(ValueError, match="at least 2"):
        ds.threshold([1.0])
    with pytest.raises(ValueError, match="far"):
        ds.threshold([1.0, 2.0], far=1.5)
    with pytest.raises(ValueError, match="one hit/miss per size"):
        ds.pod_hit_miss([0.1, 0.2], [True])
    with pytest.raises(ValueError, match="link"):
        ds.pod_hit_miss([0.1, 0.2], [True, False], link="cauchit")
    with pytest.raises(ValueError, match="0 <= k <= n"):
        ds.proportion_interval(5, 3)
