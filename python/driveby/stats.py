"""driveby's detection statistics on your own arrays (docs/python.md).

The functions call the C++ statistics layer that ``driveby analyze`` runs
(stats/: the same code, the same options), so scores from field data or
another tool get exactly the numbers analyze would write for them:

- :func:`threshold` - the alarm threshold at a false-alarm rate from healthy
  scores: empirical quantile, its distribution-free upper bound, and the
  generalised-Pareto tail fit beyond the sample (thresholds.csv);
- :func:`roc` - the empirical ROC, AUC with DeLong and bootstrap intervals,
  the operating point at the FAR (roc.csv, auc.csv);
- :func:`pod_hit_miss` - POD(a) from hits and misses (MIL-HDBK-1823A GLM,
  a90 and a90/95; pod.csv, pod_curve.csv);
- :func:`pod_ahat` - POD(a) from a-hat vs a (log-log regression with a
  decision threshold; ahat.csv);
- :func:`proportion_interval` - Wilson and Clopper-Pearson intervals.

Inputs are array-likes of finite numbers; NaN, infinity, wrong shapes or too
few values raise ``ValueError`` naming the argument and the reason.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional

import numpy as np

from . import _driveby
from ._arrays import finite_1d

__all__ = ["Threshold", "Roc", "PodFit", "AhatFit", "Proportion", "threshold", "roc", "pod_hit_miss", "pod_ahat",
           "proportion_interval"]


def _values(func: str, name: str, x: Any, least: int = 1) -> np.ndarray:
    a = finite_1d(func, name, x, shape_text="1-D", finite_text="values must be finite", unit="values",
                  advice="; drop or impute them first")
    if a.size < least:
        raise ValueError(f"{func}(): {name} has {a.size} values: needs at least {least}")
    return a


def _level(func: str, name: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, numbers.Real):
        raise TypeError(f"{func}(): {name} must be a number (got {type(v).__name__})")
    v = float(v)
    if not (0.0 < v < 1.0):
        raise ValueError(f"{func}(): {name}={v}: must be in (0, 1)")
    return v


def _nan(v: float) -> Optional[float]:
    return None if v is None or (isinstance(v, float) and math.isnan(v)) else v


# ------------------------------------------------------------------ threshold

@dataclass
class Threshold:
    """The alarm threshold (alarm iff score > value) at false-alarm rate
    ``far``: thresholds.csv's numbers for one condition.

    ``value`` is what ``tail`` selects: with ``"gpd"`` analyze's
    recommendation (the order statistic x_(k), k = ceil((n+1)(1-far)), when
    n healthy values can certify far; else the GPD extrapolation when the
    tail fit holds; else the sample maximum, which does not certify far;
    ``source`` says which: order_statistic, gpd, sample_max), with
    ``"empirical"`` the distribution-free threshold alone (x_(k), or the
    sample maximum). ``far_status`` is ``certified``, ``model_based`` or
    ``not_certified``; ``expected_far`` and ``far_upper_bound`` (at
    ``confidence``) are what the n values certify about ``value``'s
    false-alarm rate, as in thresholds.csv. ``empirical_quantile`` is the
    type-7 (1 - far) quantile, for reference only: it does not bound the
    false-alarm rate. ``details`` holds every field (GPD fit, bounds).
    """

    value: float
    source: str
    far: float
    n: int
    empirical_quantile: float
    upper_bound: Optional[float]
    gpd_threshold: Optional[float]
    gpd_status: str
    warnings: List[str]
    details: Dict[str, Any] = field(repr=False)
    far_status: str = "not_certified"
    expected_far: float = float("nan")
    far_upper_bound: float = float("nan")


def threshold(healthy, far: float = 0.01, *, tail: str = "gpd", confidence: float = 0.95) -> Threshold:
    """Threshold at false-alarm rate ``far`` from healthy (null) scores.

    >>> import pandas as pd, driveby.stats as ds                # doctest: +SKIP
    >>> field = pd.read_csv("bridge_scores.csv")                # columns: state, score
    >>> t = ds.threshold(field.score[field.state == "healthy"], far=0.01)
    >>> t.value, t.source
    """
    h = _values("threshold", "healthy", healthy, 2)
    far = _level("threshold", "far", far)
    confidence = _level("threshold", "confidence", confidence)
    if tail not in ("gpd", "empirical"):
        raise ValueError(f"threshold(): tail={tail!r}: expected 'gpd' or 'empirical'")
    r = _driveby.stats_threshold(h, far, confidence)
    e, t = r["empirical"], r["tail"]
    if tail == "gpd":
        value, source, status, cert = (r["recommended"], r["recommended_source"], r["far_status"],
                                       r["far_certificate"])
    else:
        o = r["order_statistic"]
        value, source, status, cert = o["value"], o["source"], o["far_status"], o["far_certificate"]
    return Threshold(value=value, source=source, far=far, n=e["n"], empirical_quantile=e["quantile"],
                     upper_bound=_nan(e["upper_bound"]) if e["bound_available"] else None,
                     gpd_threshold=t["threshold"] if t else None, gpd_status=r["gpd"]["status"],
                     warnings=list(r["warnings"]), details=r, far_status=status,
                     expected_far=cert["expected_far"], far_upper_bound=cert["far_upper_bound"])


# ------------------------------------------------------------------ ROC / AUC

@dataclass
class Roc:
    """ROC of damaged vs healthy scores (alarm iff score >= threshold):
    ``curve`` a DataFrame (threshold, fpr, tpr: roc.csv's vertices), the AUC
    with its DeLong interval (``auc_lower``, ``auc_upper``: logit-Wald,
    DeLong 1988) and bootstrap percentile interval, and the operating point
    at ``far`` (``at_far``). ``details``: every auc.csv field."""

    auc: float
    auc_lower: float
    auc_upper: float
    bootstrap_lower: Optional[float]
    bootstrap_upper: Optional[float]
    curve: Any
    at_far: Dict[str, float]
    warnings: List[str]
    details: Dict[str, Any] = field(repr=False)


def roc(healthy, damaged, *, far: float = 0.01, confidence: float = 0.95, bootstrap: int = 2000, seed: int = 0,
        stream: int = 0) -> Roc:
    """ROC and AUC of ``damaged`` against ``healthy`` scores. The bootstrap
    (``bootstrap`` replicates, 0 for none) draws from driveby's counter-based
    streams keyed by ``seed`` and ``stream``: analyze uses the study's seed
    and the scenario's index, so the same pair gives auc.csv's interval."""
    import pandas as pd

    h = _values("roc", "healthy", healthy, 1)
    d = _values("roc", "damaged", damaged, 1)
    far = _level("roc", "far", far)
    confidence = _level("roc", "confidence", confidence)
    for name, v in (("bootstrap", bootstrap), ("seed", seed), ("stream", stream)):
        if isinstance(v, bool) or not isinstance(v, numbers.Integral) or not (0 <= v < 2**64):
            raise ValueError(f"roc(): {name}={v!r}: must be an integer in [0, 2**64)")
    if bootstrap > 100000:
        raise ValueError(f"roc(): bootstrap={bootstrap}: must be in [0, 100000] (analyze's --bootstrap range)")
    r = _driveby.stats_roc(h, d, far, confidence, int(bootstrap), int(seed), int(stream))
    a = r["auc"]
    return Roc(auc=a["auc"], auc_lower=a["delong_lower"], auc_upper=a["delong_upper"],
               bootstrap_lower=_nan(a["bootstrap_lower"]), bootstrap_upper=_nan(a["bootstrap_upper"]),
               curve=pd.DataFrame(r["points"]), at_far=dict(r["at_far"]), warnings=list(a["warnings"]), details=a)


# ------------------------------------------------------------------ POD

@dataclass
class PodFit:
    """A POD(a) fit. ``status`` is ``"ok"`` or why there is no estimate
    (no_variation, single_severity, complete_separation, quasi_separation,
    not_converged, nonpositive_slope, ...). ``a_p_status`` says whether the
    data support a90 and a90/95 (``ok``, or a90_above_data, a90_below_data,
    a90_95_above_data, slope_not_significant: the statuses of analyze's
    pod.csv and ahat.csv); ``a_p`` (a90) and ``a_p_conf`` (a90/95, by
    ``a_p_conf_method``: the likelihood-ratio bound for hit/miss, as
    pod.csv's a90_95_fraction, the Wald/delta bound for a-hat, as ahat.csv's)
    are None unless the data support them (``details`` keeps the fit's own
    ``a_p``). ``curve``: a DataFrame of severity,
    pod and its one-sided pointwise bounds."""

    status: str
    a_p: Optional[float]
    a_p_conf: Optional[float]
    mu: Optional[float]
    sigma: Optional[float]
    curve: Any
    warnings: List[str]
    details: Dict[str, Any] = field(repr=False)
    a_p_status: str = "ok"
    a_p_conf_method: str = "wald"


AhatFit = PodFit


def _curve_range(func, size, curve_min, curve_max):
    lo = float(np.min(size)) / 2 if curve_min is None else float(curve_min)
    hi = float(np.max(size)) * 4 if curve_max is None else float(curve_max)
    if not (0 < lo < hi):
        raise ValueError(f"{func}(): the curve's range [{lo}, {hi}] must be positive and increasing")
    return lo, hi


def _pod_result(r) -> PodFit:
    import pandas as pd

    ok = r["status"] == "ok"
    has = ok or r["status"] == "nonpositive_slope"
    # What the data support, as pod.csv / ahat.csv report it (None elsewhere).
    a_p, a_p_conf = _nan(r["a_p_reported"]), _nan(r["a_p_conf"])
    return PodFit(status=r["status"], a_p=a_p, a_p_conf=a_p_conf,
                  mu=r["mu"] if has else None, sigma=r["sigma"] if has else None,
                  curve=pd.DataFrame(r["curve"]), warnings=list(r["warnings"]), details=r,
                  a_p_status=r.get("a_p_status", r["status"]), a_p_conf_method=r.get("a_p_conf_method", "wald"))


def pod_hit_miss(size, hit, *, link: str = "logit", pod: float = 0.9, confidence: float = 0.95,
                 curve_min: Optional[float] = None, curve_max: Optional[float] = None,
                 points: int = 101) -> PodFit:
    """POD from hit/miss data: a GLM of hit on log(size) (MIL-HDBK-1823A),
    ``link`` ``"logit"``, ``"probit"`` or ``"cloglog"``; a90 (``pod``) and
    a90/95 (``confidence``, the likelihood-ratio bound; the Wald/delta bound
    in ``details["a_p_conf_wald"]``), the curve over
    [curve_min, curve_max] (default: half the smallest to four times the
    largest size). ``size`` > 0 in any unit (the fit uses its logarithm);
    ``hit`` booleans (or 0/1)."""
    a = _values("pod_hit_miss", "size", size, 2)
    h = np.asarray(hit)
    if h.shape != a.shape:
        raise ValueError(f"pod_hit_miss(): hit has shape {h.shape}, size {a.shape}: one hit/miss per size")
    if h.dtype != bool:
        if h.dtype.kind not in "biuf" or not np.all((h == 0) | (h == 1)):
            raise ValueError("pod_hit_miss(): hit must be booleans or 0/1")
        h = h.astype(bool)
    if np.any(a <= 0):
        raise ValueError(f"pod_hit_miss(): size[{int(np.flatnonzero(a <= 0)[0])}] <= 0: sizes must be positive")
    if link not in ("logit", "probit", "cloglog"):
        raise ValueError(f"pod_hit_miss(): link={link!r}: expected 'logit', 'probit' or 'cloglog'")
    lo, hi = _curve_range("pod_hit_miss", a, curve_min, curve_max)
    r = _driveby.stats_pod_hit_miss(a, np.ascontiguousarray(h), link, _level("pod_hit_miss", "pod", pod),
                                    _level("pod_hit_miss", "confidence", confidence), lo, hi, int(points))
    return _pod_result(r)


def pod_ahat(size, response, decision: float, *, pod: float = 0.9, confidence: float = 0.95,
             curve_min: Optional[float] = None, curve_max: Optional[float] = None, points: int = 101) -> PodFit:
    """POD from a-hat vs a: log(response) = b0 + b1 log(size) + N(0, tau^2),
    POD(a) = P(response > decision); points with size or response <= 0 are
    left out (``details["left_out"]``). a90 and a90/95 are given only inside
    the sizes fitted and when the slope is significant (one-sided t test,
    ``details["slope_p_value"]`` < 1 - confidence); else ``a_p_status`` says
    why and ``details["pod_at_max"]`` / ``["pod_at_max_lower"]`` give the
    model's POD at the largest size fitted."""
    a = _values("pod_ahat", "size", size, 3)
    y = _values("pod_ahat", "response", response, 3)
    if y.shape != a.shape:
        raise ValueError(f"pod_ahat(): response has {y.size} values, size {a.size}: one response per size")
    if isinstance(decision, bool) or not isinstance(decision, numbers.Real) or not (decision > 0 and
                                                                                     math.isfinite(decision)):
        raise ValueError(f"pod_ahat(): decision={decision!r}: must be a positive finite number")
    pos = a[a > 0]
    lo, hi = _curve_range("pod_ahat", pos if pos.size else a, curve_min, curve_max)
    r = _driveby.stats_pod_ahat(a, y, float(decision), _level("pod_ahat", "pod", pod),
                                _level("pod_ahat", "confidence", confidence), lo, hi, int(points))
    return _pod_result(r)


# ------------------------------------------------------------------ proportions

@dataclass
class Proportion:
    successes: int
    trials: int
    estimate: float
    lower: float
    upper: float
    method: str
    confidence: float


def proportion_interval(k: int, n: int, *, confidence: float = 0.95, method: str = "exact") -> Proportion:
    """Two-sided interval for a proportion k/n: ``method`` ``"exact"``
    (Clopper-Pearson 1934) or ``"wilson"`` (Wilson 1927)."""
    for name, v in (("k", k), ("n", n)):
        if isinstance(v, bool) or not isinstance(v, numbers.Integral) or not (0 <= v < 2**63):
            raise ValueError(f"proportion_interval(): {name}={v!r}: must be an integer in [0, 2**63)")
    if n < 1 or k > n:
        raise ValueError(f"proportion_interval(): k={k}, n={n}: needs 0 <= k <= n and n >= 1")
    if method not in ("exact", "wilson"):
        raise ValueError(f"proportion_interval(): method={method!r}: expected 'exact' or 'wilson'")
    r = _driveby.stats_proportion(int(k), int(n), _level("proportion_interval", "confidence", confidence))
    return Proportion(successes=int(k), trials=int(n), estimate=r["estimate"], lower=r[method + "_lower"],
                      upper=r[method + "_upper"], method=method, confidence=r["confidence"])
