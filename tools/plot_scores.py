#!/usr/bin/env python3
"""AUC vs crossings per assessment for every score of studies with [scores].

    plot_scores.py OUT.png LABEL=ANALYZE_DIR [LABEL=ANALYZE_DIR ...]

Reads each directory's frontier.csv (written by `driveby analyze` for a
study with [scores]: a `score` column) and draws one row of panels per
directory (one panel per feature variant): the AUC with its DeLong interval
against n for each score, solid for the largest damage, dashed for the
others. Needs numpy and matplotlib (Debian's python3-matplotlib).
"""
import csv
import os
import sys

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main(argv):
    if len(argv) < 3:
        print(__doc__)
        return 2
    out, runs = argv[1], [a.split("=", 1) for a in argv[2:]]
    tables = []
    for label, d in runs:
        with open(os.path.join(d, "frontier.csv"), newline="") as f:
            tables.append((label, list(csv.DictReader(f))))
    features = []
    for _, rows in tables:
        for r in rows:
            if r["feature"] not in features:
                features.append(r["feature"])
    fig, axes = plt.subplots(len(tables), len(features), figsize=(5.2 * len(features), 3.8 * len(tables)),
                             squeeze=False, sharey=True)
    colours = {"di": "0.3", "mahalanobis": "tab:blue", "pca": "tab:green", "regressed": "tab:red"}
    for i, (label, rows) in enumerate(tables):
        severities = sorted({float(r["severity"]) for r in rows})
        for j, feat in enumerate(features):
            ax = axes[i][j]
            mine = [r for r in rows if r["feature"] == feat]
            for score in dict.fromkeys(r["score"] for r in mine):
                for sev in severities:
                    pts = sorted((r for r in mine if r["score"] == score and float(r["severity"]) == sev),
                                 key=lambda r: int(r["crossings"]))
                    if not pts:
                        continue
                    n = [int(r["crossings"]) for r in pts]
                    y = [float(r["auc"]) for r in pts]
                    lo = [y[k] - float(pts[k]["auc_lower"]) for k in range(len(pts))]
                    hi = [float(pts[k]["auc_upper"]) - y[k] for k in range(len(pts))]
                    ax.errorbar(n, y, yerr=[lo, hi], color=colours.get(score, "k"), marker="o", ms=4, capsize=2,
                                ls="-" if sev == severities[-1] else "--", alpha=0.9,
                                label="%s, %d %%" % (score, round(100 * sev)))
            ax.axhline(0.5, color="0.6", ls=":", lw=1)
            ax.set_xscale("log")
            ax.set_xticks(sorted({int(r["crossings"]) for r in mine}))
            ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: "%g" % v))
            ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
            ax.set_ylim(0.0, 1.02)
            ax.grid(alpha=0.3)
            ax.set_title("%s, feature %s" % (label, feat))
            ax.set_xlabel("crossings per assessment n")
            if j == 0:
                ax.set_ylabel("AUC (95 % DeLong CI)")
            if i == 0 and j == len(features) - 1:
                ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print("figure: " + out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
