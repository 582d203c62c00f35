"""A small study from Python: run it, load its samples, plot the ROC of each
damaged scenario against the healthy null distribution.

    PYTHONPATH=build/python /usr/bin/python3 examples/python/roc_example.py [OUT_DIR]

Writes OUT_DIR/roc_study.toml (examples/quickstart.toml with 15 samples per
scenario), OUT_DIR/study (the study's files) and OUT_DIR/roc.png; about ten
seconds on two idle cores. docs/python.md describes the API.
"""
import os
import re
import sys
import tempfile

import matplotlib

matplotlib.use("Agg")  # no display needed
import matplotlib.pyplot as plt

import driveby

# examples/quickstart.toml (144 km/h, low-disturbance track, 5 % noise;
# healthy, 10 % and 25 % stiffness loss at mid-span) with fewer samples.
QUICKSTART = os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir, "quickstart.toml")
SAMPLES = 15


def main(out_dir):
    os.makedirs(out_dir, exist_ok=True)
    config = os.path.join(out_dir, "roc_study.toml")
    with open(QUICKSTART) as f:
        study = re.sub(r"(?m)^samples = \d+", f"samples = {SAMPLES}", f.read())
    with open(config, "w") as f:
        f.write(study)
    study_dir = os.path.join(out_dir, "study")
    resume = os.path.exists(os.path.join(study_dir, "study.json"))

    def progress(p):
        print(f"\r{p['done']}/{p['total']} samples", end="", file=sys.stderr, flush=True)

    driveby.run_study(config, study_dir, resume=resume, progress=progress)
    print(file=sys.stderr)

    samples = driveby.load_study(study_dir)
    per_sample = samples.drop_duplicates(["scenario", "sample"])
    print(per_sample.groupby("scenario_damage")["di_max"].describe())

    result = driveby.analyze(study_dir, bootstrap=200)
    roc, auc = result["roc"], result["auc"]
    fig, ax = plt.subplots(figsize=(4.5, 4.5))
    for damage, curve in roc.groupby("damage", sort=False):
        a = auc.loc[auc["damage"] == damage, "auc"].iloc[0]
        ax.plot(curve["fpr"], curve["tpr"], marker=".", label=f"{damage} (AUC {a:.2f})")
    ax.plot([0, 1], [0, 1], color="grey", lw=0.8, ls=":")
    ax.set_xlabel("false-alarm rate")
    ax.set_ylabel("detection rate")
    ax.set_title("DI max over frames, 144 km/h")
    ax.legend(loc="lower right")
    fig.tight_layout()
    png = os.path.join(out_dir, "roc.png")
    fig.savefig(png, dpi=120)
    print(f"wrote {png}")
    return png


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else tempfile.mkdtemp(prefix="driveby_roc_"))
