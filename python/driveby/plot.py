# This file stays whole (not a package): the driveby binary carries it as its
# one plotting script (apps/cli/plot_script.hpp, written to one temporary file
# and run by python3), and CMake and the wheel backend ship driveby/*.py only.
"""driveby.plot: matplotlib figures of crossings, features and detection
statistics (docs/python.md), and the figures of ``driveby analyze``.

Every drawing function takes ``ax=`` (a matplotlib Axes; a new figure when
None) and returns the Axes, so panels compose::

    import matplotlib.pyplot as plt, driveby, driveby.plot as dp
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    dp.response(driveby.simulate("crossing.toml"), ["bridge_mid_a"], ax=a)
    dp.roc(driveby.stats.roc(healthy, damaged), ax=b)
    dp.save(fig, "figure.svg")          # SVG, PDF or PNG by the file name

:func:`analysis_figures` draws the figures ``driveby analyze`` writes, from
an analysis folder's CSV files. This file is also the command's plotting
script: the ``driveby`` binary carries a copy of it and runs it as
``python3 plot.py ANALYSIS_DIR [--format png|svg|pdf]`` (so the figures are
the same from the command line and from Python, with or without the
package installed). It therefore imports nothing from the package.
"""

from __future__ import annotations

import csv
import json
import math
import os
import sys

try:
    import numpy as np
    import matplotlib
    import matplotlib.ticker
except ImportError as _e:  # pragma: no cover
    if __name__ == "__main__":
        sys.stderr.write("plot.py: %s: needs numpy and matplotlib (Debian: apt-get install python3-matplotlib)\n" % _e)
        sys.exit(3)
    raise

__all__ = ["response", "mfcc", "di_span", "di_distributions", "roc", "pod", "frontier", "condition_tail", "save",
           "analysis_figures"]

HEALTHY = "#1f77b4"
DAMAGED = ["#d62728", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"]
FORMATS = ("png", "svg", "pdf")


def _plt():
    import matplotlib.pyplot as plt

    return plt


def _axes(ax, figsize=(6.4, 4.4)):
    if ax is not None:
        return ax
    _, ax = _plt().subplots(figsize=figsize)
    return ax


def color(k):
    return DAMAGED[k % len(DAMAGED)]


def fmt(v, digits=3):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "n/a"
    return "%.*g" % (digits, v)


def pct(v):
    return "%s %%" % fmt(100.0 * v)


def fnum(s):
    if s is None:
        return math.nan
    if isinstance(s, (int, float)):
        return float(s)
    return float(s) if s != "" else math.nan


def _col(table, name):
    """A column of a DataFrame, a dict of arrays or a list of row dicts."""
    if isinstance(table, list):
        return np.array([fnum(r[name]) for r in table])
    return np.asarray(table[name], dtype=float)


def save(fig, path, dpi=110):
    """Writes a figure (or the figure of an Axes) to ``path``; the format
    follows the file name: .png, .svg or .pdf."""
    fig = getattr(fig, "figure", fig)
    ext = os.path.splitext(str(path))[1].lower().lstrip(".")
    if ext not in FORMATS:
        raise ValueError("save(): %s: the file name must end in .png, .svg or .pdf" % path)
    fig.savefig(path, dpi=dpi, format=ext)
    return path


# ------------------------------------------------------------------ crossings and features

def response(sim, channels=None, *, ax=None, x="t"):
    """Response channels of one crossing against time (``x="t"``, s) or
    the front axle's position (``x="x_front"``, m). ``sim``: a
    driveby.Simulation or a dict of arrays (response.csv's columns);
    ``channels``: names (default: every channel)."""
    data = getattr(sim, "response", sim)
    ax = _axes(ax)
    names = [c for c in data if c not in ("t", "x_front")] if channels is None else list(channels)
    for k, c in enumerate(names):
        if c not in data:
            raise ValueError("response(): no channel %r (have: %s)" % (c, ", ".join(data)))
        ax.plot(np.asarray(data[x]), np.asarray(data[c]), lw=1.0, color=color(k) if k else HEALTHY, label=c)
    ax.set_xlabel("time t [s]" if x == "t" else "front axle position [m]")
    ax.set_ylabel("response (units of each channel, docs/outputs.md)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return ax


def mfcc(coefficients, *, position=None, t=None, names=None, ax=None):
    """MFCC per frame (frames x coefficients) as an image: frames along x
    (their position along the span in m, or centre time in s, when given)."""
    c = np.asarray(getattr(coefficients, "mfcc", coefficients), dtype=float)
    if position is None and hasattr(coefficients, "position"):
        position = coefficients.position
    if c.ndim != 2:
        raise ValueError("mfcc(): coefficients must be frames x coefficients (got shape %s)" % (c.shape,))
    ax = _axes(ax)
    xs = position if position is not None else t
    x = np.arange(c.shape[0]) if xs is None else np.asarray(xs, dtype=float)
    im = ax.pcolormesh(x, np.arange(c.shape[1]), c.T, shading="nearest", cmap="viridis")
    ax.figure.colorbar(im, ax=ax, label="coefficient value [-]")
    ax.set_xlabel("frame position along the span [m]" if position is not None else
                  ("frame centre time [s]" if t is not None else "frame"))
    ax.set_ylabel("MFCC coefficient k")
    if names is not None and len(names) <= 20:
        ax.set_yticks(np.arange(len(names)), names, fontsize=7)
    return ax


def di_span(position, di, *, ax=None, label=None, color_=None, damage_at=None):
    """DI along the span: a line for one assessment (1-D ``di``), or the
    median with 5-95 % and 25-75 % sample bands for samples x frames."""
    ax = _axes(ax)
    x = np.asarray(position, dtype=float)
    d = np.asarray(di, dtype=float)
    c = color_ or HEALTHY
    if d.ndim == 1:
        ax.plot(x, d, color=c, lw=1.6, label=label or "DI")
    else:
        q = np.nanpercentile(d, [5, 25, 50, 75, 95], axis=0)
        _span_bands(ax, x, q[0], q[1], q[2], q[3], q[4], c, label)
    if damage_at is not None:
        ax.axvline(damage_at, color="k", ls=":", lw=1.2, label="damage at %s m" % fmt(damage_at))
    ax.set_xlabel("position along the span x [m]")
    ax.set_ylabel("DI per frame [-]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7.5)
    return ax


def _span_bands(ax, x, q05, q25, q50, q75, q95, c, label=None):
    ax.fill_between(x, q05, q95, color=c, alpha=0.18, label="5-95 % of samples")
    ax.fill_between(x, q25, q75, color=c, alpha=0.35, label="25-75 %")
    ax.plot(x, q50, color=c, lw=1.8, label="median" if label is None else label + ", median")


def _within_support(x, y, values):
    """A kernel density is drawn only over the scores' support: a score
    that is never negative (DI, distances) gets no density below 0."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if len(values) and np.min(values) >= 0:
        keep = x >= 0
        return x[keep], y[keep]
    return x, y


def di_distributions(healthy, damaged=None, *, threshold=None, threshold_label=None, densities=None, ax=None,
                     score="DI", title=None):
    """Histograms (and, given ``densities``, kernel densities) of healthy
    vs damaged scores. ``damaged``: an array, or a dict name -> array;
    ``densities``: dict name -> (x, density), "healthy" for the healthy one
    (e.g. analyze's distributions.csv); ``threshold`` a vertical line."""
    ax = _axes(ax)
    null = np.asarray(healthy, dtype=float)
    groups = {} if damaged is None else (dict(damaged) if isinstance(damaged, dict) else {"damaged": damaged})
    groups = {k: np.asarray(v, dtype=float) for k, v in groups.items()}
    allv = np.concatenate([null] + list(groups.values()))
    nb = int(min(30, max(8, round(2 * len(allv) ** (1 / 3)))))  # Rice rule
    bins = np.linspace(allv.min(), allv.max(), nb + 1) if allv.max() > allv.min() else 10
    ax.hist(null, bins=bins, density=True, color=HEALTHY, alpha=0.35, label="healthy (n = %d)" % len(null))
    for k, (name, v) in enumerate(groups.items()):
        ax.hist(v, bins=bins, density=True, color=color(k), alpha=0.35, label="%s (n = %d)" % (name, len(v)))
    for k, (name, xy) in enumerate((densities or {}).items()):
        values = null if name == "healthy" else groups.get(name, allv)
        x, y = _within_support(xy[0], xy[1], values)
        c = HEALTHY if name == "healthy" else color(list(groups).index(name) if name in groups else k)
        ax.plot(x, y, color=c, lw=1.5, label="%s, kernel density" % name)
    if threshold is not None and not math.isnan(threshold):
        ax.axvline(threshold, color="k", ls="--", lw=1.2, label=threshold_label or "threshold %s" % fmt(threshold))
    ax.set_xlabel(score)
    ax.set_ylabel("probability density [1/%s]" % score.split(",")[0].split(" [")[0])
    if title:
        ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7.5)
    return ax


# ------------------------------------------------------------------ ROC, POD, frontier

def roc(result, *, ax=None, label=None, far=None, color_=None, chance=True, point=None):
    """An empirical ROC curve. ``result``: a driveby.stats.Roc (its AUC and
    DeLong interval go into the label), or a table with fpr and tpr columns
    (roc.csv's rows of one scenario); ``far`` draws the FAR line, ``point``
    an (fpr, tpr) operating point."""
    ax = _axes(ax, (5.8, 5.4))
    c = color_ or DAMAGED[0]
    curve = getattr(result, "curve", result)
    if hasattr(result, "auc") and not isinstance(result, dict):
        text = "AUC %s [%s, %s]" % (fmt(result.auc), fmt(result.auc_lower), fmt(result.auc_upper))
        label = text if label is None else "%s: %s" % (label, text)
        if point is None and far is not None:
            point = (result.at_far["fpr"], result.at_far["tpr"])
    if chance:
        ax.plot([0, 1], [0, 1], color="0.6", ls=":", lw=1, label="chance (AUC 0.5)")
    ax.plot(_col(curve, "fpr"), _col(curve, "tpr"), color=c, lw=1.8, label=label)
    if point is not None:
        ax.plot([point[0]], [point[1]], "o", color=c, ms=5)
    if far is not None:
        ax.axvline(far, color="k", ls="--", lw=1, label="FAR %s" % fmt(far))
    ax.set_xlim(-0.01, 1.01)
    ax.set_ylim(-0.01, 1.01)
    ax.set_xlabel("false-alarm rate (healthy crossings flagged) [-]")
    ax.set_ylabel("true-positive rate (damaged crossings flagged) [-]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    return ax


def pod(fit=None, *, data=None, ax=None, percent=True, confidence=0.95, pod_level=0.9, status=None, a90=None,
        a90_95=None, link="logistic", notes=()):
    """POD vs severity: the fitted curve with its pointwise band, the
    observed hit rates with their intervals, a90 and a90/95.

    ``fit``: a driveby.stats.PodFit or a table with severity, pod, lower,
    upper (pod_curve.csv); ``data``: a table with severity, hit_rate and
    wilson_lower/wilson_upper (pod_data.csv), or lower/upper. a90 and a90/95
    are drawn only when the status is ok and they lie within the severities
    studied; otherwise the legend says where they are (or why there are
    none). With a single severity no curve is drawn: the data cannot
    support one. ``notes``: more lines for the figure's note box."""
    ax = _axes(ax, (6.4, 4.8))
    scale = 100.0 if percent else 1.0
    curve = getattr(fit, "curve", fit)
    if fit is not None and hasattr(fit, "status"):
        status = fit.status if status is None else status
        a90 = fit.a_p if a90 is None else a90
        a90_95 = fit.a_p_conf if a90_95 is None else a90_95
    xs = None
    if data is not None and len(_col(data, "severity")):
        xs = _col(data, "severity") * scale
        ys = _col(data, "hit_rate")
        lo_name = "wilson_lower" if _has(data, "wilson_lower") else "lower"
        hi_name = "wilson_upper" if _has(data, "wilson_upper") else "upper"
        lo = ys - _col(data, lo_name)
        hi = _col(data, hi_name) - ys
    single = xs is not None and len(np.unique(xs)) < 2
    if curve is not None and not single and len(_col(curve, "severity")):
        x = _col(curve, "severity") * scale
        ax.fill_between(x, _col(curve, "lower"), _col(curve, "upper"), color=HEALTHY, alpha=0.2,
                        label="%d %% pointwise band (one-sided %d %% bounds)" %
                        (round(100 * (2 * confidence - 1)), round(100 * confidence)))
        ax.plot(x, _col(curve, "pod"), color=HEALTHY, lw=2, label="%s POD fit" % link)
    if xs is not None:
        ax.errorbar(xs, ys, yerr=[lo, hi], fmt="s", color="k", ms=5, capsize=3,
                    label="observed hit rate (%d %% interval)" % round(100 * confidence))
        ax.axvspan(xs.min(), xs.max(), color="0.85", alpha=0.4, lw=0, label="severities studied")
    ax.axhline(pod_level, color="0.5", ls=":", lw=1)
    studied = (xs.min() / scale, xs.max() / scale) if xs is not None else None
    notes = list(notes)
    if single:
        notes.append("one severity studied: no POD curve")
    elif status not in (None, "ok"):
        notes.append("no a90: %s" % str(status).replace("_", " "))
    for v, name, col in ((a90, "a90", "g"), (a90_95, "a90/95", "r")):
        if status not in (None, "ok") or single or v is None or math.isnan(fnum(v)):
            continue
        v = fnum(v)
        if studied is None or studied[0] <= v <= studied[1]:
            ax.axvline(v * scale, color=col, ls="--", lw=1.2,
                       label="%s = %s" % (name, pct(v) if percent else fmt(v)))
        else:
            side = "above" if v > studied[1] else "below"
            notes.append("%s %s the severities studied (%s-%s)" % (
                name, side, *((pct(s) if percent else fmt(s)) for s in studied)))
    if notes:
        ax.text(0.03, 0.55, "\n".join(notes), transform=ax.transAxes, fontsize=9,
                bbox=dict(facecolor="white", edgecolor="0.5"))
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("severity: bending-stiffness loss f_sr [%s]" % ("%" if percent else "-"))
    ax.set_ylabel("probability of detection [-]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, loc="upper left", framealpha=0.9)
    return ax


def _has(table, name):
    if isinstance(table, list):
        return bool(table) and name in table[0]
    return name in table


def frontier(table, *, metric="auc", ax=None, target=None, confidence=0.95, far=None):
    """A detectability frontier: ``metric`` ("auc" or "detection_rate") with
    its interval against the number of crossings combined n (log axis), one
    line per (scenario, feature). ``table``: frontier.csv's rows (a
    DataFrame or a list of dicts)."""
    ax = _axes(ax, (5.8, 4.6))
    rows = table.to_dict("records") if hasattr(table, "to_dict") else list(table)
    lo_name, hi_name = ("auc_lower", "auc_upper") if metric == "auc" else ("detection_lower", "detection_upper")
    series = []
    for r in rows:
        k = (r["scenario"], r.get("feature", "default"))
        if k not in series:
            series.append(k)
    feats = sorted({str(f) for _, f in series})
    for j, (sc, feat) in enumerate(series):
        pts = sorted((r for r in rows if (r["scenario"], r.get("feature", "default")) == (sc, feat)),
                     key=lambda r: int(r["crossings"]))
        n = np.array([int(r["crossings"]) for r in pts], dtype=float)
        need = pts[0].get("crossings_needed")
        need = "" if need is None or (isinstance(need, float) and math.isnan(need)) else need
        name = "%s (%s), %s%s" % (pts[0]["damage"], _severity_text(pts[0]), feat,
                                  "; needs n = %s" % need if need != "" else "")
        ls = ["-", "--", ":", "-."][feats.index(str(feat)) % 4]
        y = np.array([fnum(r[metric]) for r in pts])
        yl = np.array([fnum(r[lo_name]) for r in pts])
        yh = np.array([fnum(r[hi_name]) for r in pts])
        ax.errorbar(n, y, yerr=[np.nan_to_num(y - yl), np.nan_to_num(yh - y)], color=color(j), ls=ls, marker="o",
                    ms=4, capsize=3, label=name)
    if metric == "auc":
        ax.axhline(0.5, color="0.6", ls=":", lw=1, label="chance (AUC 0.5)")
        ax.set_ylabel("AUC [-] (%d %% DeLong CI)" % round(100 * confidence))
    else:
        if target is not None:
            ax.axhline(target, color="k", ls="--", lw=1, label="target POD %s (lower bound)" % fmt(target))
        ax.set_ylabel("detection rate%s [-] (%d %% Clopper-Pearson)" % (
            "" if far is None else " at FAR %s" % fmt(far), round(100 * confidence)))
    ax.set_xscale("log")
    ns = sorted({int(r["crossings"]) for r in rows})
    if ns:
        ax.set_xticks(ns)  # the n tested, no others
    ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: "%g" % v))
    ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.set_xlabel("crossings combined per assessment n (log scale)")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7.5)
    return ax


def condition_tail(table, axis="speed_offset_kmh", *, ax=None, score="score"):
    """The healthy score's tail against a measured condition (analyze's
    condition_tail.csv, one group): bars of healthy assessments per bin of
    ``axis`` (``speed_offset_kmh`` or ``payload_offset``) with those above
    the threshold in red, and each bin's maximum score (markers, log scale
    on the right axis) against the threshold line."""
    ax = _axes(ax)
    rows = table.to_dict("records") if hasattr(table, "to_dict") else list(table)
    rows = [r for r in rows if r["axis"] == axis]
    if not rows:
        raise ValueError("condition_tail(): no rows for axis %r" % axis)
    lo = np.array([fnum(r["bin_lo"]) for r in rows])
    hi = np.array([fnum(r["bin_hi"]) for r in rows])
    # Open ends: as wide as the neighbouring closed bin.
    width = np.nanmedian(hi - lo) if np.isfinite(hi - lo).any() else 1.0
    lo = np.where(np.isnan(lo), hi - width, lo)
    hi = np.where(np.isnan(hi), lo + width, hi)
    mid, w = (lo + hi) / 2, (hi - lo) * 0.9
    healthy = np.array([fnum(r["healthy"]) for r in rows])
    above = np.array([fnum(r["above_threshold"]) for r in rows])
    ax.bar(mid, healthy, width=w, color=HEALTHY, alpha=0.45, label="healthy assessments (n = %d)" % healthy.sum())
    ax.bar(mid, above, width=w, color=DAMAGED[0], alpha=0.8, label="above the threshold (%d)" % above.sum())
    ax.set_xlabel({"speed_offset_kmh": "speed offset from the grid speed [km/h]",
                   "payload_offset": "payload offset (factor - 1) [-]"}.get(axis, axis))
    ax.set_ylabel("assessments per bin")
    tw = ax.twinx()
    mx = np.array([fnum(r["max"]) for r in rows])
    thr = fnum(rows[0]["threshold"])
    tw.plot(mid, mx, "o", color="k", ms=4, label="max %s in the bin" % score)
    if np.isfinite(thr):
        tw.axhline(thr, color="k", ls="--", lw=1, label="threshold %s" % fmt(thr))
    if np.all(mx[np.isfinite(mx)] > 0) and np.isfinite(mx).any():
        tw.set_yscale("log")
    tw.set_ylabel("%s (log)" % score)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = tw.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=7.5, loc="upper left")
    ax.grid(alpha=0.3)
    return ax


# ------------------------------------------------------------------ analyze's figures

def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _severity_text(sc):
    if sc.get("random") in (True, "1", "true"):
        return "drawn severity"
    return pct(fnum(sc["severity"]))


def cond_text(sc):
    return "%s km/h, track %s" % (fmt(fnum(sc["speed_kmh"])), sc["track_class"])


def scenario_title(sc):
    if sc["healthy"]:
        return "%s: no damage" % sc["damage"]
    if sc.get("random"):
        # scenarios.csv's severity and position of a random case bound what
        # the draws can reach; they are not the damage of any one sample.
        return "%s: drawn damage (severity up to %s, per sample)" % (sc["damage"], pct(fnum(sc["severity"])))
    return "%s: stiffness loss %s at x = %s m" % (sc["damage"], pct(fnum(sc["severity"])), fmt(sc["position"]))


class _Writer:
    def __init__(self, out, ext, verbose):
        self.out, self.ext, self.verbose, self.written = out, ext, verbose, []

    def __call__(self, fig, stem):
        path = os.path.join(self.out, "%s.%s" % (stem, self.ext))
        save(fig, path)
        _plt().close(fig)
        self.written.append(path)
        if self.verbose:  # the command reads these lines
            print("figure: " + path, flush=True)


def grid(n, width=5.2, height=3.9, ncols_max=3, sharey=False):
    ncols = min(n, ncols_max)
    nrows = int(math.ceil(n / ncols))
    fig, axes = _plt().subplots(nrows, ncols, figsize=(width * ncols, height * nrows + 0.6), squeeze=False,
                                sharey=sharey)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    return fig, list(axes.flat[:n])


def score_axis(inputs):
    """The axis label of the assessed score: which score (DI unless
    --score chose another) and how it was summarised (--summary)."""
    score = inputs.get("score") or "di"
    name = "DI" if score == "di" else "%s score" % score
    summary = inputs.get("summary", "max")
    if summary == "zmax":
        # The score is the z-score, not the DI itself.
        return "zmax: max over frames of the %s's per-frame z-score [-]" % name
    return "%s, %s [-]" % (name, inputs.get("summary_axis", summary))


def _short(axis):
    """The score's name alone ("DI", "zmax", "pca score") for titles."""
    return axis.split(",")[0].split(":")[0]


def analysis_figures(d, out=None, *, format="png", verbose=False):
    """Draws analyze's figures from the analysis folder ``d`` (report.json
    and the CSV tables) into ``out`` (default ``d/figures``), as PNG, SVG or
    PDF; returns the files written."""
    if format not in FORMATS:
        raise ValueError("analysis_figures(): format=%r: expected one of %s" % (format, ", ".join(FORMATS)))
    with open(os.path.join(d, "report.json")) as f:
        report = json.load(f)
    inputs = report["inputs"]
    axis = score_axis(inputs)
    tables = {}
    for name in ("assessments", "distributions", "roc", "auc", "thresholds", "pod", "pod_curve", "pod_data", "span"):
        path = os.path.join(d, name + ".csv")
        tables[name] = read_csv(path) if os.path.exists(path) else []
    out = os.path.join(d, "figures") if out is None else out
    os.makedirs(out, exist_ok=True)
    w = _Writer(out, format, verbose)
    random_names = {s["damage"] for s in report["scenarios"] if s.get("random")}
    # One set of figures per (feature, crossings) variant: rows and report
    # entries carry both keys only when the study has variants to tell apart.
    variants = []
    for s in report["scenarios"]:
        v = (s.get("feature"), s.get("crossings"))
        if v not in variants:
            variants.append(v)
    for v in variants:
        def mine(rows):
            return [r for r in rows if v[0] is None or (r["feature"] == v[0] and int(r["crossings"]) == v[1])]
        sub = {k: mine(t) for k, t in tables.items()}
        sub_report = [s for s in report["scenarios"] if (s.get("feature"), s.get("crossings")) == v]
        suffix = "" if v[0] is None else "_%s_n%d" % (v[0], v[1])
        variant = "feature %s, n = %d crossings" % (v[0] or "default", v[1] or 1)
        _variant_figures(sub, sub_report, inputs, axis, variant, suffix, w)
    path = os.path.join(d, "frontier.csv")
    frontier_rows = read_csv(path) if os.path.exists(path) else []
    for r in frontier_rows:
        r["random"] = r["damage"] in random_names
    _frontier_figures(frontier_rows, inputs, w)
    _random_damage_figures(d, inputs, axis, w)
    path = os.path.join(d, "condition_tail.csv")
    if os.path.exists(path):
        _condition_tail_figures(read_csv(path), axis, w)
    return w.written


def _condition_tail_figures(rows, axis, w):
    """condition_tail.csv: per (feature, n, speed, track class) the healthy
    tail against the speed and the payload offsets."""
    def key(r):
        return (r.get("feature"), r.get("crossings"), r["speed_kmh"], r["track_class"])

    keys = []
    for r in rows:
        if key(r) not in keys:
            keys.append(key(r))
    for k in keys:
        mine = [r for r in rows if key(r) == k]
        # An axis whose healthy assessments all fall in one bin (nominal
        # operation: no speed or payload drawn) has no tail to show.
        axes_present = [a for a in ("speed_offset_kmh", "payload_offset") if sum(r["axis"] == a for r in mine) > 1]
        if not axes_present:
            continue
        fig, axes = _plt().subplots(1, len(axes_present), figsize=(6.2 * len(axes_present), 4.4), squeeze=False)
        for ax, a in zip(axes[0], axes_present):
            condition_tail(mine, a, ax=ax, score=_short(axis))
        feature, n, speed, track = k
        fig.suptitle("Healthy %s tail vs measured conditions, %s km/h, track %s; feature %s, n = %s crossings" % (
            _short(axis), fmt(float(speed)), track, feature or "default", n or 1), fontsize=10)
        fig.tight_layout()
        w(fig, "condition_tail_%skmh_%s%s" % (fmt(float(speed), 12), track,
                                              "" if feature in (None, "") else "_%s_n%s" % (feature, n)))


def _frontier_figures(rows, inputs, w):
    far, conf, target = inputs["far"], inputs["confidence"], inputs.get("pod", 0.9)
    score = inputs.get("score")
    if rows and "score" in rows[0]:  # a study with [scores]: the figure shows the --score analysed
        rows = [r for r in rows if r["score"] == score]
    conds = []
    for r in rows:
        k = (r["speed_kmh"], r["track_class"])
        if k not in conds:
            conds.append(k)
    for speed, track in conds:
        mine = [r for r in rows if (r["speed_kmh"], r["track_class"]) == (speed, track)]
        if len({r["crossings"] for r in mine}) < 2:
            continue  # one n: no curve to draw (a default study makes no frontier figure)
        fig, axes = _plt().subplots(1, 2, figsize=(11.5, 4.6))
        frontier(mine, metric="auc", ax=axes[0], confidence=conf)
        frontier(mine, metric="detection_rate", ax=axes[1], confidence=conf, target=target, far=far)
        fig.suptitle("Detectability frontier, %s km/h, track %s, %s" % (fmt(float(speed)), track, score_axis(inputs)),
                     fontsize=10)
        fig.tight_layout()
        w(fig, "frontier_%skmh_%s" % (fmt(float(speed), 12), track))


def _variant_figures(tables, scenarios, inputs, axis, variant, suffix, w):
    far = inputs["far"]
    conf = inputs["confidence"]
    crossings = tables["assessments"]
    auc = {int(r["scenario"]): r for r in tables["auc"]}

    di_of, kde_of, span_of = {}, {}, {}
    for r in crossings:
        di_of.setdefault(int(r["scenario"]), []).append(float(r["di"]))
    for r in tables["distributions"]:
        x, y = kde_of.setdefault(int(r["scenario"]), ([], []))
        x.append(float(r["x"]))
        y.append(float(r["density"]))
    for r in tables["span"]:
        span_of.setdefault(int(r["scenario"]), []).append(r)

    def cond_key(speed, track):
        return (float(speed), track)

    def thr_source(r):
        # thresholds.csv's far_status (when the file has it) says whether the
        # data certify the FAR asked.
        st = r.get("far_status")
        if st and st != "certified":
            return "%s, FAR %s" % (r["source"].replace("_", " "), st.replace("_", " "))
        return r["source"].replace("_", " ")

    threshold_of = {cond_key(r["speed_kmh"], r["track_class"]): (fnum(r["threshold"]), thr_source(r))
                    for r in tables["thresholds"]}
    conditions = []
    for s in scenarios:
        k = cond_key(s["speed_kmh"], s["track_class"])
        if k not in [c[0] for c in conditions]:
            conditions.append((k, s["condition"] + suffix))

    for key, label in conditions:
        members = [s for s in scenarios if cond_key(s["speed_kmh"], s["track_class"]) == key and s["samples"] > 0]
        if not members:
            continue
        healthy = [s for s in members if s["healthy"]]
        damaged = [s for s in members if not s["healthy"]]
        ctext = "%s; %s" % (cond_text(members[0]), variant)
        null = [v for s in healthy for v in di_of.get(s["scenario"], [])]
        thr_value, thr_source = threshold_of.get(key, (math.nan, ""))

        # 1. Score distributions, healthy vs each damaged scenario.
        if damaged and null:
            fig, axes = grid(len(damaged))
            hk = [s["scenario"] for s in healthy]
            for ax, s in zip(axes, damaged):
                name = s["damage"]
                dens = {}
                if len(hk) == 1 and hk[0] in kde_of:
                    dens["healthy"] = kde_of[hk[0]]
                if s["scenario"] in kde_of:
                    dens[name] = kde_of[s["scenario"]]
                di_distributions(null, {name: di_of.get(s["scenario"], [])}, densities=dens, ax=ax, score=axis,
                                 threshold=thr_value, title=scenario_title(s),
                                 threshold_label="threshold at FAR %s (%s)" % (fmt(far), thr_source))
            fig.suptitle("Score distributions, healthy vs damaged: %s" % ctext, fontsize=10)
            fig.tight_layout()
            w(fig, "di_distributions_%s" % label)

        # 2. ROC curves.
        rocd = [s for s in damaged if s["scenario"] in auc]
        if rocd:
            fig, ax = _plt().subplots(figsize=(5.8, 5.4))
            for k, s in enumerate(rocd):
                pts = [r for r in tables["roc"] if int(r["scenario"]) == s["scenario"]]
                a = auc[s["scenario"]]
                roc(pts, ax=ax, color_=color(k), chance=k == 0, point=(fnum(a["fpr_at_far"]), fnum(a["tpr_at_far"])),
                    label="%s (%s, n = %s vs %s): AUC %s [%s, %s]" % (
                        s["damage"], _severity_text(s), a.get("n_damaged", "?"), a.get("n_healthy", "?"),
                        fmt(fnum(a["auc"])), fmt(fnum(a["delong_lower"])), fmt(fnum(a["delong_upper"]))))
            ax.axvline(far, color="k", ls="--", lw=1, label="FAR %s" % fmt(far))
            ax.legend(fontsize=7.5, loc="lower right")
            ax.set_title("ROC, %s\n(%s; %d %% DeLong CI; dot: best rule at the FAR)" % (
                ctext, axis.split(" [")[0], round(100 * conf)), fontsize=9)
            fig.tight_layout()
            w(fig, "roc_%s" % label)

        # 3. POD vs severity (fixed damage cases only: a random case has its own figure).
        prow = [r for r in tables["pod"] if cond_key(r["speed_kmh"], r["track_class"]) == key]
        if prow:
            p = prow[0]
            curve = [r for r in tables["pod_curve"] if cond_key(r["speed_kmh"], r["track_class"]) == key]
            data = [r for r in tables["pod_data"] if cond_key(r["speed_kmh"], r["track_class"]) == key]
            fig, ax = _plt().subplots(figsize=(6.4, 4.8))
            status, a90, a90_95, notes = _pod_row(p)
            pod(curve or None, data=data or None, ax=ax, confidence=conf, pod_level=inputs.get("pod_level", 0.9),
                status=status, a90=a90, a90_95=a90_95, link=inputs.get("pod_link", "logit"), notes=notes)
            n = sum(int(float(r.get("n", 0) or 0)) for r in data) if data and "n" in data[0] else None
            ax.set_title("POD vs severity, %s%s\n(hit: %s > %s, threshold at FAR %s)" % (
                ctext, "" if n is None else ", %d assessments" % n, _short(axis), fmt(fnum(p["threshold"])),
                fmt(far)), fontsize=9)
            fig.tight_layout()
            w(fig, "pod_%s" % label)

        # 4. DI along the span with sample quantile bands.
        with_span = [s for s in healthy + damaged if s["scenario"] in span_of]
        if with_span:
            fig, axes = grid(len(with_span), sharey=True)
            href = span_of[healthy[0]["scenario"]] if healthy and healthy[0]["scenario"] in span_of else None
            for ax, s in zip(axes, with_span):
                rows = span_of[s["scenario"]]
                c = HEALTHY if s["healthy"] else color(damaged.index(s))
                x = [float(r["position"]) for r in rows]
                _span_bands(ax, x, *([float(r[q]) for r in rows] for q in ("q05", "q25", "q50", "q75", "q95")), c)
                if href is not None and not s["healthy"]:
                    ax.plot([float(r["position"]) for r in href], [float(r["q50"]) for r in href], color=HEALTHY,
                            ls="--", lw=1, label="healthy median")
                if not s["healthy"] and s["position"] is not None and not s.get("random"):
                    ax.axvline(s["position"], color="k", ls=":", lw=1.2, label="damage at %s m" % fmt(s["position"]))
                ax.set_xlabel("position along the span x [m]")
                ax.set_ylabel("DI per frame [-]")
                ax.set_title("%s (n = %d)" % (scenario_title(s), s["samples"]), fontsize=9)
                ax.grid(alpha=0.3)
                ax.legend(fontsize=7.5)
                ax.tick_params(labelleft=True)
            fig.suptitle("DI along the span (per frame), %s" % ctext, fontsize=10)
            fig.tight_layout()
            w(fig, "di_span_%s" % label)


def _pod_row(p):
    """(status, a90, a90/95, notes) of a pod.csv / pod_severity.csv row.
    pod.csv names a90 by its unit (a90_fraction, a90_95_fraction: empty
    unless the data support it) and says why not in a90_status; older files
    have a90, a90_95 and the fit's status only."""
    if "a90_status" in p:
        status = p["a90_status"] or p.get("status", "")
        a90, a90_95 = fnum(p.get("a90_fraction")), fnum(p.get("a90_95_fraction"))
        notes = []
        if status not in ("ok", ""):
            notes.append("a90 status: %s" % status.replace("_", " "))
        if p.get("a90_95_method"):
            notes.append("a90/95 by the %s bound" % p["a90_95_method"].replace("_", "-"))
        if p.get("hit_rate_at_largest") not in (None, ""):
            notes.append("observed hit rate at %s: %s [%s, %s]" % (
                pct(fnum(p["largest_severity_fraction"])), fmt(fnum(p["hit_rate_at_largest"])),
                fmt(fnum(p["hit_rate_at_largest_lower"])), fmt(fnum(p["hit_rate_at_largest_upper"]))))
        # The values were left empty where unsupported: draw what is there.
        return ("ok" if p.get("status") == "ok" else p.get("status")), a90, a90_95, notes
    return p.get("status"), fnum(p.get("a90")), fnum(p.get("a90_95")), []


def _random_damage_figures(d, inputs, axis, w):
    path = os.path.join(d, "random_damage_data.csv")
    if not os.path.exists(path):
        return
    data = read_csv(path)
    curves = read_csv(os.path.join(d, "pod_severity_curve.csv"))
    pods = read_csv(os.path.join(d, "pod_severity.csv"))
    ahats = read_csv(os.path.join(d, "ahat.csv"))
    level = inputs.get("pod_level", 0.9)

    def key(r):
        return (r["speed_kmh"], r["track_class"], r.get("feature"), r.get("crossings"))

    keys = []
    for r in data:
        if key(r) not in keys:
            keys.append(key(r))
    for k in keys:
        speed, track, feature, n = k
        label = "%skmh_%s" % (fmt(float(speed), 12), track) + ("" if feature is None else "_%s_n%s" % (feature, n))
        title = "%s km/h, track %s, feature %s, n = %s crossings" % (fmt(float(speed)), track, feature or "default",
                                                                       n or 1)
        rows = [r for r in data if key(r) == k]
        pr = next((r for r in pods if key(r) == k), None)
        ahat = next((r for r in ahats if key(r) == k), None)
        sev = np.array([fnum(r["severity"]) for r in rows])
        hit = np.array([int(r["hit"]) == 1 for r in rows])
        score = np.array([fnum(r["summary"]) for r in rows])
        thr = fnum(pr["threshold"]) if pr else math.nan
        ok = sev > 0

        # 1. POD vs drawn severity.
        fig, ax = _plt().subplots(figsize=(6.4, 4.4))
        for method, c, name in (("hit_miss", DAMAGED[0], "hit/miss GLM"), ("ahat", DAMAGED[2], "a-hat vs a")):
            cr = [r for r in curves if key(r) == k and r["method"] == method]
            if not cr:
                continue
            x = [fnum(r["severity"]) for r in cr]
            ax.plot(x, [fnum(r["pod"]) for r in cr], color=c, lw=1.8, label=name)
            ax.fill_between(x, [fnum(r["lower"]) for r in cr], [fnum(r["upper"]) for r in cr], color=c, alpha=0.15,
                            label="%s, pointwise %s %% bounds" % (name, fmt(100 * inputs["confidence"])))
        if ok.sum() > 0:
            edges = np.linspace(sev[ok].min(), sev[ok].max(), 9)
            at = np.clip(np.digitize(sev[ok], edges) - 1, 0, 7)
            mids, rates = [], []
            for b in range(8):
                m = at == b
                if m.sum() > 0:
                    mids.append(sev[ok][m].mean())
                    rates.append(hit[ok][m].mean())
            ax.scatter(mids, rates, color="k", s=22, zorder=3, label="observed hit rate (8 severity bins)")
        lo_x = sev[ok].min() / 1.1 if ok.sum() > 0 else 0.01
        hi_x = sev[ok].max() * 1.1 if ok.sum() > 0 else 1.0
        notes = []
        for r, c, name in ((pr, DAMAGED[0], "hit/miss"), (ahat, DAMAGED[2], "a-hat")):
            if r is None:
                continue
            status, a90, a90_95, more = _pod_row(r) if "a90_status" in r else (r.get("status", "ok"), fnum(
                r.get("a90")), fnum(r.get("a90_95")), [])
            notes += ["%s: %s" % (name, m) for m in more]
            if status not in ("ok", "", None):
                notes.append("%s: no a90 (%s)" % (name, status.replace("_", " ")))
                continue
            for v, ls, what in ((a90, "--", "a90"), (a90_95, ":", "a90/95")):
                if math.isnan(v):
                    continue
                if ok.sum() > 0 and sev[ok].min() <= v <= sev[ok].max():
                    ax.axvline(v, color=c, ls=ls, lw=1.2, label="%s %s = %s" % (name, what, fmt(v)))
                else:
                    notes.append("%s %s outside the drawn severities" % (name, what))
        if notes:
            ax.text(0.35, 0.05, "\n".join(notes), transform=ax.transAxes, fontsize=8,
                    bbox=dict(facecolor="white", edgecolor="0.5"))
        ax.set_xscale("log")
        ax.set_xlim(lo_x, hi_x)
        ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: "%g" % v))
        ax.xaxis.set_minor_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: "%g" % v))
        ax.axhline(level, color="0.5", lw=0.8)
        ax.set_xlabel("drawn severity (stiffness loss f_sr) [-] (log)")
        ax.set_ylabel("probability of detection [-]")
        ax.set_ylim(-0.02, 1.02)
        ax.set_title("POD vs drawn severity, %s, %d assessments\n(hit: %s > %s at FAR %s)" % (
            title, len(rows), _short(axis), fmt(thr), fmt(inputs["far"])), fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left", framealpha=0.9)
        fig.tight_layout()
        w(fig, "pod_severity_%s" % label)

        # 2. a-hat vs a.
        pos = (score > 0) & (sev > 0)
        if pos.sum() > 2 and ahat is not None and not math.isnan(fnum(ahat["b1"])):
            fig, ax = _plt().subplots(figsize=(6.4, 4.4))
            ax.scatter(sev[pos], score[pos], s=9, alpha=0.6, color=HEALTHY, label="assessments (n = %d)" % pos.sum())
            x = np.linspace(np.log(sev[pos].min()), np.log(sev[pos].max()), 50)
            b0, b1, tau = fnum(ahat["b0"]), fnum(ahat["b1"]), fnum(ahat["tau"])
            ax.plot(np.exp(x), np.exp(b0 + b1 * x), color=DAMAGED[2], lw=1.8,
                    label="ln ahat = %s + %s ln a (tau %s, R^2 %s)" % (fmt(b0), fmt(b1), fmt(tau),
                                                                       fmt(fnum(ahat["r_squared"]))))
            ax.fill_between(np.exp(x), np.exp(b0 + b1 * x - 1.645 * tau), np.exp(b0 + b1 * x + 1.645 * tau),
                            color=DAMAGED[2], alpha=0.12, label="fit +/- 1.645 tau")
            if not math.isnan(thr) and thr > 0:
                ax.axhline(thr, color="k", ls="--", lw=1.1, label="decision ahat_dec = threshold %s" % fmt(thr))
            if ahat.get("a90_status"):  # what the fit supports about a90 (ahat.csv), never a number off the data
                st, a90, a95 = ahat["a90_status"], fnum(ahat.get("a90_fraction")), fnum(ahat.get("a90_95_fraction"))
                if st == "ok":
                    note = "a90 = %s, a90/95 = %s (Wald)" % (fmt(a90), fmt(a95))
                elif not math.isnan(a90):
                    note = "a90 = %s; a90/95 %s" % (fmt(a90), st.replace("_", " "))
                else:
                    note = "no a90: %s" % st.replace("_", " ")
                    if ahat.get("pod_at_largest") not in (None, ""):
                        note += "\nPOD at %s: %s (lower bound %s)" % (
                            fmt(fnum(ahat["largest_severity_fraction"])), fmt(fnum(ahat["pod_at_largest"])),
                            fmt(fnum(ahat["pod_at_largest_lower"])))
                ax.text(0.98, 0.04, note, transform=ax.transAxes, fontsize=8, ha="right",
                        bbox=dict(facecolor="white", edgecolor="0.5"))
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel("drawn severity a [-] (log)")
            ax.set_ylabel(axis + " (log)")
            ax.set_title("a-hat vs a, %s\n(residuals: normality p %s, variance ratio p %s, curvature p %s)" % (
                title, fmt(fnum(ahat["normality_p"])), fmt(fnum(ahat["variance_p"])), fmt(fnum(ahat["curvature_p"]))),
                fontsize=9)
            ax.grid(alpha=0.3, which="both")
            ax.legend(fontsize=7, loc="upper left", framealpha=0.9)
            fig.tight_layout()
            w(fig, "ahat_%s" % label)

        # 3. Localisation error vs drawn position.
        xs = np.array([fnum(r["position"]) for r in rows])
        err = np.array([fnum(r["error"]) for r in rows])
        good = np.isfinite(xs) & np.isfinite(err)
        if good.sum() > 0:
            fig, ax = _plt().subplots(figsize=(6.4, 4.4))
            lp = os.path.join(d, "localisation_position.csv")
            lrows = read_csv(lp) if os.path.exists(lp) else []
            tol = fnum(lrows[0]["tolerance"]) if lrows else math.nan
            m = good & hit
            ax.scatter(xs[m], err[m], s=10, color=DAMAGED[0], alpha=0.7, label="detected (n = %d)" % m.sum())
            m = good & ~hit
            ax.scatter(xs[m], err[m], s=10, color="0.55", alpha=0.6, label="missed (n = %d)" % m.sum())
            if not math.isnan(tol):
                ax.axhspan(-tol, tol, color=HEALTHY, alpha=0.12, label="tolerance +/- %s m" % fmt(tol))
            ax.axhline(0, color="k", lw=0.8)
            ax.set_xlabel("drawn damage position (region centre) [m]")
            ax.set_ylabel("localisation error: peak - true position [m]")
            ax.set_title("Localisation vs drawn position, %s" % title, fontsize=9)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7.5)
            fig.tight_layout()
            w(fig, "localisation_position_%s" % label)


def main(argv):
    """The command's entry: plot.py ANALYSIS_DIR [--format png|svg|pdf].
    Prints "figure: PATH" per file; exit code 2 for a bad directory."""
    args = list(argv[1:])
    ext = "png"
    if "--format" in args:
        i = args.index("--format")
        if i + 1 >= len(args) or args[i + 1] not in FORMATS:
            sys.stderr.write("plot.py: --format must be one of %s\n" % ", ".join(FORMATS))
            return 2
        ext = args[i + 1]
        del args[i:i + 2]
    if len(args) != 1:
        sys.stderr.write("usage: plot.py ANALYSIS_DIR [--format png|svg|pdf]\n")
        return 2
    d = args[0]
    if not os.path.exists(os.path.join(d, "report.json")):
        sys.stderr.write("plot.py: %s: no report.json; run driveby analyze first\n" % d)
        return 2
    matplotlib.use("Agg")
    analysis_figures(d, format=ext, verbose=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
