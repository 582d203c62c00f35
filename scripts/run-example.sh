#!/usr/bin/env bash
# README command 1: install, build, run the bundled example.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh
# A second run resumes: it finds the study complete (or finishes an interrupted
# one); --resume refuses a directory holding no study, so the first run starts it.
resume=""
[ -f out/quickstart/study.json ] && resume="--resume"
./build/bin/driveby study examples/quickstart.toml --out out/quickstart $resume
echo "study results in out/quickstart/ (samples.csv, scenarios.csv, study.json; see docs/studies.md)"
# Detection statistics and figures of the study: thresholds, ROC/AUC, POD, localisation (docs/analysis.md),
# into out/quickstart/analysis/max-di/ (each summary rule and score has its own folder; --out chooses another).
./build/bin/driveby analyze out/quickstart
./build/bin/driveby modes examples/paper_144kmh.toml --out out/paper_144kmh
./build/bin/driveby simulate examples/paper_144kmh.toml --out out/paper_144kmh
echo "results in out/paper_144kmh/ (response.csv, run.json, modes.csv; see docs/outputs.md)"
