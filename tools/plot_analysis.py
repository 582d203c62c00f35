#!/usr/bin/python3
"""Figures of `driveby analyze` (docs/analysis.md), made from its CSV files.

    /usr/bin/python3 tools/plot_analysis.py ANALYSIS_DIR

reads ANALYSIS_DIR/report.json, assessments.csv, distributions.csv, roc.csv,
thresholds.csv, pod.csv, pod_curve.csv, pod_data.csv, span.csv and
frontier.csv, and writes per condition (speed, track class) into
ANALYSIS_DIR/figures/ (with several (feature, crossings) variants, <cond> is
followed by _<feature>_n<crossings> for the first four):

  di_distributions_<cond>.png  DI histogram + kernel density, healthy vs each damaged scenario
  roc_<cond>.png               empirical ROC per damaged scenario, AUC and its CI in the legend
  pod_<cond>.png               POD vs severity: fitted curve, confidence band, observed hit rates
  di_span_<cond>.png           DI along the span: median and 5-95 % / 25-75 % sample bands per scenario
  frontier_<cond>.png          AUC and detection rate at the FAR vs the number of crossings n (log axis),
                               one line per damage case and feature, with their intervals (only when
                               the condition was assessed at two or more n)

With damage drawn per sample (a random damage case: pod_severity_curve.csv,
random_damage_data.csv, ahat.csv, localisation_position.csv), per condition
and variant (<cond> as above, always with _<feature>_n<crossings> when the
files carry them):

  pod_severity_<cond>.png      POD vs the drawn severity: hit/miss and a-hat fits with their bands,
                               observed hit rates in severity bins, a90 and a90/95
  ahat_<cond>.png              score vs drawn severity (log-log), the a-hat fit and the decision threshold
  localisation_position_<cond>.png  localisation error vs the drawn position, hits and misses

Prints "figure: PATH" per file. Exit code 3 when numpy/matplotlib are
missing (Debian: apt-get install python3-matplotlib), 2 for a bad directory.
`driveby analyze` carries a copy of this script and runs it unless --no-figures.
"""
import csv
import json
import math
import os
import sys

try:
    import numpy as np
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker
except ImportError as e:  # pragma: no cover
    sys.stderr.write("plot_analysis.py: %s: needs numpy and matplotlib (Debian: apt-get install python3-matplotlib)\n" % e)
    sys.exit(3)

HEALTHY = "#1f77b4"
DAMAGED = ["#d62728", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"]


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def fnum(s):
    return float(s) if s not in ("", None) else math.nan


def color(k):
    return DAMAGED[k % len(DAMAGED)]


def cond_text(sc):
    return "%s km/h, track %s" % (fmt(sc["speed_kmh"]), sc["track_class"])


def fmt(v, digits=3):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "n/a"
    return "%.*g" % (digits, v)


def pct(v):
    return "%s %%" % fmt(100.0 * v)


def scenario_title(sc):
    if sc["healthy"]:
        return "%s: no damage" % sc["damage"]
    return "%s: stiffness loss %s at x = %s m" % (sc["damage"], pct(sc["severity"]), fmt(sc["position"]))


def save(fig, path, written):
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(path)
    print("figure: " + path, flush=True)


def grid(n, width=5.2, height=3.9, ncols_max=3, sharey=False):
    ncols = min(n, ncols_max)
    nrows = int(math.ceil(n / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(width * ncols, height * nrows + 0.6), squeeze=False, sharey=sharey)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    return fig, list(axes.flat[:n])


def main(argv):
    if len(argv) != 2:
        sys.stderr.write("usage: plot_analysis.py ANALYSIS_DIR\n")
        return 2
    d = argv[1]
    try:
        with open(os.path.join(d, "report.json")) as f:
            report = json.load(f)
    except (OSError, ValueError) as e:
        sys.stderr.write("plot_analysis.py: %s: no readable report.json (%s); run driveby analyze first\n" % (d, e))
        return 2
    inputs = report["inputs"]
    axis = "DI, %s [-]" % inputs["summary_axis"]
    far = inputs["far"]
    conf = inputs["confidence"]
    tables = {name: read_csv(os.path.join(d, name + ".csv"))
              for name in ("assessments", "distributions", "roc", "auc", "thresholds", "pod", "pod_curve", "pod_data",
                           "span")}
    out = os.path.join(d, "figures")
    os.makedirs(out, exist_ok=True)
    written = []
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
        note = "" if v[0] is None else " [feature %s, n = %d]" % (v[0], v[1])
        plot_variant(sub, sub_report, inputs, axis + note, suffix, out, written)
    frontier = read_csv(os.path.join(d, "frontier.csv")) if os.path.exists(os.path.join(d, "frontier.csv")) else []
    plot_frontier(frontier, inputs, out, written)
    plot_random_damage(d, inputs, axis, out, written)
    return 0


def plot_random_damage(d, inputs, axis, out, written):
    path = os.path.join(d, "random_damage_data.csv")
    if not os.path.exists(path):
        return
    data = read_csv(path)
    curves = read_csv(os.path.join(d, "pod_severity_curve.csv"))
    pods = read_csv(os.path.join(d, "pod_severity.csv"))
    ahats = read_csv(os.path.join(d, "ahat.csv"))
    level = inputs.get("pod_level", 0.9) if isinstance(inputs, dict) else 0.9

    def key(r):
        return (r["speed_kmh"], r["track_class"], r.get("feature"), r.get("crossings"))

    keys = []
    for r in data:
        if key(r) not in keys:
            keys.append(key(r))
    for k in keys:
        speed, track, feature, n = k
        label = "%skmh_%s" % (fmt(float(speed), 12), track) + ("" if feature is None else "_%s_n%s" % (feature, n))
        title = "%s km/h, track %s" % (fmt(float(speed)), track) + ("" if feature is None else
                                                                    ", feature %s, n = %s" % (feature, n))
        rows = [r for r in data if key(r) == k]
        pod = next((r for r in pods if key(r) == k), None)
        ahat = next((r for r in ahats if key(r) == k), None)
        sev = np.array([fnum(r["severity"]) for r in rows])
        hit = np.array([int(r["hit"]) == 1 for r in rows])
        score = np.array([fnum(r["summary"]) for r in rows])
        thr = fnum(pod["threshold"]) if pod else math.nan

        # 1. POD vs drawn severity.
        fig, ax = plt.subplots(figsize=(6.4, 4.4))
        for method, c, name in (("hit_miss", DAMAGED[0], "hit/miss GLM"), ("ahat", DAMAGED[2], "a-hat vs a")):
            cr = [r for r in curves if key(r) == k and r["method"] == method]
            if not cr:
                continue
            x = [fnum(r["severity"]) for r in cr]
            ax.plot(x, [fnum(r["pod"]) for r in cr], color=c, lw=1.8, label=name)
            ax.fill_between(x, [fnum(r["lower"]) for r in cr], [fnum(r["upper"]) for r in cr], color=c, alpha=0.15,
                            label="%s, pointwise %s %% bounds" % (name, fmt(100 * inputs["confidence"])))
        ok = sev > 0
        if ok.sum() > 0:
            edges = np.linspace(sev[ok].min(), sev[ok].max(), 9)
            at = np.clip(np.digitize(sev[ok], edges) - 1, 0, 7)
            mids, rates, counts = [], [], []
            for b in range(8):
                m = at == b
                if m.sum() > 0:
                    mids.append(sev[ok][m].mean())
                    rates.append(hit[ok][m].mean())
                    counts.append(int(m.sum()))
            ax.scatter(mids, rates, color="k", s=22, zorder=3, label="observed hit rate (8 severity bins)")
        lo_x = sev[ok].min() / 1.1 if ok.sum() > 0 else 0.01
        hi_x = sev[ok].max() * 1.1 if ok.sum() > 0 else 1.0
        for r, c, name in ((pod, DAMAGED[0], "hit/miss"), (ahat, DAMAGED[2], "a-hat")):
            if r is None:
                continue
            for v, ls, what in ((fnum(r["a90_fraction"]), "--", "a90"), (fnum(r["a90_95_fraction"]), ":", "a90/95")):
                if math.isnan(v):
                    continue
                text = "%s %s = %s" % (name, what, fmt(v))
                if lo_x <= v <= hi_x:
                    ax.axvline(v, color=c, ls=ls, lw=1.2, label=text)
                else:
                    ax.plot([], [], color=c, ls=ls, lw=1.2, label=text + " (off scale)")
        ax.set_xscale("log")
        ax.set_xlim(lo_x, hi_x)
        ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: "%g" % v))
        ax.xaxis.set_minor_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: "%g" % v))
        ax.axhline(level, color="0.5", lw=0.8)
        ax.set_xlabel("drawn severity (stiffness loss f_sr) [-] (log)")
        ax.set_ylabel("probability of detection [-]")
        ax.set_ylim(-0.02, 1.02)
        ax.set_title("POD vs drawn severity, %s\n(hit: score > %s at FAR %s)" % (title, fmt(thr), fmt(inputs["far"])),
                     fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left", framealpha=0.9)
        fig.tight_layout()
        save(fig, os.path.join(out, "pod_severity_%s.png" % label), written)

        # 2. a-hat vs a.
        pos = (score > 0) & (sev > 0)
        if pos.sum() > 2 and ahat is not None and not math.isnan(fnum(ahat["b1"])):
            fig, ax = plt.subplots(figsize=(6.4, 4.4))
            ax.scatter(sev[pos], score[pos], s=9, alpha=0.6, color=HEALTHY, label="assessments (n = %d)" % pos.sum())
            x = np.linspace(np.log(sev[pos].min()), np.log(sev[pos].max()), 50)
            b0, b1, tau = fnum(ahat["b0"]), fnum(ahat["b1"]), fnum(ahat["tau"])
            ax.plot(np.exp(x), np.exp(b0 + b1 * x), color=DAMAGED[2], lw=1.8,
                    label="ln ahat = %s + %s ln a (tau %s, R^2 %s)" % (fmt(b0), fmt(b1), fmt(tau), fmt(fnum(ahat["r_squared"]))))
            ax.fill_between(np.exp(x), np.exp(b0 + b1 * x - 1.645 * tau), np.exp(b0 + b1 * x + 1.645 * tau),
                            color=DAMAGED[2], alpha=0.12, label="fit +/- 1.645 tau")
            if not math.isnan(thr) and thr > 0:
                ax.axhline(thr, color="k", ls="--", lw=1.1, label="decision ahat_dec = threshold %s" % fmt(thr))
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
            save(fig, os.path.join(out, "ahat_%s.png" % label), written)

        # 3. Localisation error vs drawn position.
        xs = np.array([fnum(r["position"]) for r in rows])
        err = np.array([fnum(r["error"]) for r in rows])
        good = np.isfinite(xs) & np.isfinite(err)
        if good.sum() > 0:
            fig, ax = plt.subplots(figsize=(6.4, 4.4))
            tol = fnum(read_csv(os.path.join(d, "localisation_position.csv"))[0]["tolerance"]) \
                if os.path.exists(os.path.join(d, "localisation_position.csv")) and \
                read_csv(os.path.join(d, "localisation_position.csv")) else math.nan
            m = good & hit
            ax.scatter(xs[m], err[m], s=10, color=DAMAGED[0], alpha=0.7, label="detected (n = %d)" % m.sum())
            m = good & ~hit
            ax.scatter(xs[m], err[m], s=10, color="0.55", alpha=0.6, label="missed (n = %d)" % m.sum())
            if not math.isnan(tol):
                ax.axhspan(-tol, tol, color=HEALTHY, alpha=0.12, label="tolerance +/- %s m" % fmt(tol))
            ax.axhline(0, color="k", lw=0.8)
            ax.set_xlabel("drawn damage position (region centre) [m]")
            ax.set_ylabel("localisation error: peak - true position [m]")
            ax.set_title("Localisation vs drawn position, %s" % title, fontsize=10)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7.5)
            fig.tight_layout()
            save(fig, os.path.join(out, "localisation_position_%s.png" % label), written)


def plot_frontier(rows, inputs, out, written):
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
        series = []
        for r in mine:
            k = (r["scenario"], r["feature"])
            if k not in series:
                series.append(k)
        fig, axes = plt.subplots(1, 2, figsize=(11.5, 4.6))
        for j, (sc, feat) in enumerate(series):
            pts = sorted((r for r in mine if (r["scenario"], r["feature"]) == (sc, feat)), key=lambda r: int(r["crossings"]))
            n = np.array([int(r["crossings"]) for r in pts], dtype=float)
            need = pts[0]["crossings_needed"]
            name = "%s (%s), %s%s" % (pts[0]["damage"], pct(float(pts[0]["severity"])), feat,
                                      "; needs n = %s" % need if need else "")
            ls = ["-", "--", ":", "-."][sorted({f for _, f in series}).index(feat) % 4]
            for ax, col, lo, hi in ((axes[0], "auc", "auc_lower", "auc_upper"),
                                    (axes[1], "detection_rate", "detection_lower", "detection_upper")):
                y = np.array([fnum(r[col]) for r in pts])
                yl = np.array([fnum(r[lo]) for r in pts])
                yh = np.array([fnum(r[hi]) for r in pts])
                ax.errorbar(n, y, yerr=[np.nan_to_num(y - yl), np.nan_to_num(yh - y)], color=color(j), ls=ls, marker="o",
                            ms=4, capsize=3, label=name)
        axes[0].axhline(0.5, color="0.6", ls=":", lw=1, label="chance (AUC 0.5)")
        axes[1].axhline(target, color="k", ls="--", lw=1, label="target POD %s (lower bound)" % fmt(target))
        for ax, ylab in ((axes[0], "AUC [-] (%d %% DeLong CI)" % round(100 * conf)),
                         (axes[1], "detection rate at FAR %s [-] (%d %% Clopper-Pearson)" % (fmt(far), round(100 * conf)))):
            ax.set_xscale("log")
            ax.set_xticks(sorted({int(r["crossings"]) for r in mine}))  # the n tested, no others
            ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: "%g" % v))
            ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
            ax.set_xlabel("crossings combined per assessment n (log scale)")
            ax.set_ylabel(ylab)
            ax.set_ylim(-0.02, 1.02)
            ax.grid(alpha=0.3, which="both")
            ax.legend(fontsize=7.5)
        fig.suptitle("Detectability frontier, %s km/h, track %s%s" % (fmt(float(speed)), track,
                                                                   ", score %s" % score if score else ""))
        fig.tight_layout()
        save(fig, os.path.join(out, "frontier_%skmh_%s.png" % (fmt(float(speed), 12), track)), written)


def plot_variant(tables, scenarios, inputs, axis, suffix, out, written):
    far = inputs["far"]
    conf = inputs["confidence"]
    report = {"scenarios": scenarios}
    crossings = tables["assessments"]
    dist = tables["distributions"]
    roc = tables["roc"]
    auc = {int(r["scenario"]): r for r in tables["auc"]}
    thr = tables["thresholds"]
    pod = tables["pod"]
    podc = tables["pod_curve"]
    podd = tables["pod_data"]
    span = tables["span"]

    di_of = {}
    for r in crossings:
        di_of.setdefault(int(r["scenario"]), []).append(float(r["di"]))
    kde_of = {}
    for r in dist:
        kde_of.setdefault(int(r["scenario"]), ([], []))
        kde_of[int(r["scenario"])][0].append(float(r["x"]))
        kde_of[int(r["scenario"])][1].append(float(r["density"]))
    span_of = {}
    for r in span:
        span_of.setdefault(int(r["scenario"]), []).append(r)

    def cond_key(speed, track):
        return (float(speed), track)

    threshold_of = {cond_key(r["speed_kmh"], r["track_class"]): (fnum(r["threshold"]), r["source"]) for r in thr}
    conditions = []
    for s in report["scenarios"]:
        k = cond_key(s["speed_kmh"], s["track_class"])
        if k not in [c[0] for c in conditions]:
            conditions.append((k, s["condition"] + suffix))

    for key, label in conditions:
        members = [s for s in report["scenarios"] if cond_key(s["speed_kmh"], s["track_class"]) == key and s["samples"] > 0]
        if not members:
            continue
        healthy = [s for s in members if s["healthy"]]
        damaged = [s for s in members if not s["healthy"]]
        ctext = cond_text(members[0])
        null = [v for s in healthy for v in di_of.get(s["scenario"], [])]
        thr_value, thr_source = threshold_of.get(key, (math.nan, ""))

        # 1. DI distributions, healthy vs each damaged scenario.
        if damaged and null:
            fig, axes = grid(len(damaged))
            hk = [s["scenario"] for s in healthy]
            for k, (ax, s) in enumerate(zip(axes, damaged)):
                dv = di_of.get(s["scenario"], [])
                allv = np.array(null + dv)
                nb = int(min(30, max(8, round(2 * len(allv) ** (1 / 3)))))  # Rice rule
                bins = np.linspace(allv.min(), allv.max(), nb + 1) if allv.max() > allv.min() else 10
                ax.hist(null, bins=bins, density=True, color=HEALTHY, alpha=0.35, label="healthy (n = %d)" % len(null))
                ax.hist(dv, bins=bins, density=True, color=color(k), alpha=0.35, label="%s (n = %d)" % (s["damage"], len(dv)))
                if len(hk) == 1 and hk[0] in kde_of:
                    ax.plot(*kde_of[hk[0]], color=HEALTHY, lw=1.5, label="healthy, kernel density")
                if s["scenario"] in kde_of:
                    ax.plot(*kde_of[s["scenario"]], color=color(k), lw=1.5, label="%s, kernel density" % s["damage"])
                if not math.isnan(thr_value):
                    ax.axvline(thr_value, color="k", ls="--", lw=1.2,
                               label="threshold at FAR %s (%s)" % (fmt(far), thr_source))
                ax.set_xlabel(axis)
                ax.set_ylabel("probability density [1/DI]")
                ax.set_title(scenario_title(s), fontsize=10)
                ax.grid(alpha=0.3)
                ax.legend(fontsize=7.5)
            fig.suptitle("DI distributions, healthy vs damaged: %s" % ctext)
            fig.tight_layout()
            save(fig, os.path.join(out, "di_distributions_%s.png" % label), written)

        # 2. ROC curves.
        rocd = [s for s in damaged if s["scenario"] in auc]
        if rocd:
            fig, ax = plt.subplots(figsize=(5.8, 5.4))
            ax.plot([0, 1], [0, 1], color="0.6", ls=":", lw=1, label="chance (AUC 0.5)")
            for k, s in enumerate(rocd):
                pts = [r for r in roc if int(r["scenario"]) == s["scenario"]]
                a = auc[s["scenario"]]
                ax.plot([float(r["fpr"]) for r in pts], [float(r["tpr"]) for r in pts], color=color(k), lw=1.8,
                        label="%s (%s): AUC %s [%s, %s]" % (s["damage"], pct(s["severity"]), fmt(fnum(a["auc"])),
                                                            fmt(fnum(a["delong_lower"])), fmt(fnum(a["delong_upper"]))))
                ax.plot([fnum(a["fpr_at_far"])], [fnum(a["tpr_at_far"])], "o", color=color(k), ms=5)
            ax.axvline(far, color="k", ls="--", lw=1, label="FAR %s" % fmt(far))
            ax.set_xlim(-0.01, 1.01)
            ax.set_ylim(-0.01, 1.01)
            ax.set_xlabel("false-alarm rate (healthy crossings flagged) [-]")
            ax.set_ylabel("true-positive rate (damaged crossings flagged) [-]")
            ax.set_title("ROC, %s\n(%s, %d %% DeLong CI; dot: best rule at the FAR)" % (ctext, axis.split(" [")[0],
                                                                                     round(100 * conf)), fontsize=10)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8, loc="lower right")
            fig.tight_layout()
            save(fig, os.path.join(out, "roc_%s.png" % label), written)

        # 3. POD vs severity.
        prow = [r for r in pod if cond_key(r["speed_kmh"], r["track_class"]) == key]
        if prow:
            p = prow[0]
            fig, ax = plt.subplots(figsize=(6.4, 4.8))
            curve = [r for r in podc if cond_key(r["speed_kmh"], r["track_class"]) == key]
            data = [r for r in podd if cond_key(r["speed_kmh"], r["track_class"]) == key]
            if curve:
                x = np.array([100 * float(r["severity"]) for r in curve])
                ax.fill_between(x, [float(r["lower"]) for r in curve], [float(r["upper"]) for r in curve], color=HEALTHY,
                                alpha=0.2, label="%d %% pointwise band (one-sided %d %% bounds)" %
                                (round(100 * (2 * conf - 1)), round(100 * conf)))
                ax.plot(x, [float(r["pod"]) for r in curve], color=HEALTHY, lw=2, label="logistic POD fit")
            if data:
                xs = np.array([100 * float(r["severity"]) for r in data])
                ys = np.array([float(r["hit_rate"]) for r in data])
                lo = ys - np.array([float(r["wilson_lower"]) for r in data])
                hi = np.array([float(r["wilson_upper"]) for r in data]) - ys
                ax.errorbar(xs, ys, yerr=[lo, hi], fmt="s", color="k", ms=5, capsize=3,
                            label="observed hit rate (Wilson %d %%)" % round(100 * conf))
            ax.axhline(0.9, color="0.5", ls=":", lw=1)
            xs_all = [100 * float(r["severity"]) for r in data] + [100 * float(r["severity"]) for r in curve]
            hi_lim = min(100.0, max(xs_all) * 1.3) if xs_all else 100.0
            lo_lim = min(xs_all) / 1.3 if xs_all else 1.0
            a90, a9095 = fnum(p["a90_fraction"]), fnum(p["a90_95_fraction"])
            for v, name, col in ((a90, "a90", "g"), (a9095, "a90/95", "r")):
                if math.isnan(v):
                    continue
                if 100 * v <= hi_lim:
                    ax.axvline(100 * v, color=col, ls="--", lw=1.2, label="%s = %s" % (name, pct(v)))
                else:  # off scale: say so in the legend
                    ax.plot([], [], color=col, ls="--", lw=1.2, label="%s = %s (off scale)" % (name, pct(v)))
            if p["status"] != "ok":
                ax.text(0.03, 0.5, "no POD fit: %s" % p["status"].replace("_", " "), transform=ax.transAxes, fontsize=10,
                        bbox=dict(facecolor="white", edgecolor="0.5"))
            if data:
                ax.axvspan(min(xs), max(xs), color="0.85", alpha=0.4, lw=0, label="severities tested")
            if lo_lim > 0:
                ax.set_xscale("log")
                ax.set_xlim(lo_lim, hi_lim)
                plain = matplotlib.ticker.FuncFormatter(lambda v, _: "%g" % v)
                ax.xaxis.set_major_formatter(plain)
                ax.xaxis.set_minor_formatter(plain)
                ax.tick_params(axis="x", which="minor", labelsize=7)
            ax.set_ylim(-0.02, 1.02)
            ax.set_xlabel("severity: bending-stiffness loss f_sr [%] (log scale)")
            ax.set_ylabel("probability of detection [-]")
            ax.set_title("POD vs severity, %s\n(hit: DI > %s, threshold at FAR %s)" % (ctext, fmt(fnum(p["threshold"])),
                                                                                    fmt(far)), fontsize=10)
            ax.grid(alpha=0.3, which="both")
            ax.legend(fontsize=8, loc="upper left", framealpha=0.9)
            fig.tight_layout()
            save(fig, os.path.join(out, "pod_%s.png" % label), written)

        # 4. DI along the span with sample quantile bands.
        with_span = [s for s in healthy + damaged if s["scenario"] in span_of]
        if with_span:
            fig, axes = grid(len(with_span), sharey=True)
            href = span_of[healthy[0]["scenario"]] if healthy and healthy[0]["scenario"] in span_of else None
            for k, (ax, s) in enumerate(zip(axes, with_span)):
                rows = span_of[s["scenario"]]
                c = HEALTHY if s["healthy"] else color(damaged.index(s))
                x = [float(r["position"]) for r in rows]
                ax.fill_between(x, [float(r["q05"]) for r in rows], [float(r["q95"]) for r in rows], color=c, alpha=0.18,
                                label="5-95 % of samples")
                ax.fill_between(x, [float(r["q25"]) for r in rows], [float(r["q75"]) for r in rows], color=c, alpha=0.35,
                                label="25-75 %")
                ax.plot(x, [float(r["q50"]) for r in rows], color=c, lw=1.8, label="median")
                if href is not None and not s["healthy"]:
                    ax.plot([float(r["position"]) for r in href], [float(r["q50"]) for r in href], color=HEALTHY, ls="--",
                            lw=1, label="healthy median")
                if not s["healthy"] and s["position"] is not None:
                    ax.axvline(s["position"], color="k", ls=":", lw=1.2, label="damage at %s m" % fmt(s["position"]))
                ax.set_xlabel("position along the span x [m]")
                ax.set_ylabel("DI per frame [-]")
                ax.set_title("%s (n = %d)" % (scenario_title(s), s["samples"]), fontsize=10)
                ax.grid(alpha=0.3)
                ax.legend(fontsize=7.5)
                ax.tick_params(labelleft=True)
            fig.suptitle("DI along the span (per frame), %s" % ctext)
            fig.tight_layout()
            save(fig, os.path.join(out, "di_span_%s.png" % label), written)


if __name__ == "__main__":
    sys.exit(main(sys.argv))
