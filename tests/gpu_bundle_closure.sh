#!/usr/bin/env bash
# GpuBundle.LddClosureIsComplete: scripts/gpu-bundle.sh's assemble and check
# on the programs of this build tree (no CUDA build of its own): the bundle
# passes its check in a clean environment, and fails it once one of its
# libraries is taken out (the system's copy then loads from outside it).
#   gpu_bundle_closure.sh SOURCE_DIR BUILD_DIR SCRATCH PROGRAM...
set -euo pipefail
src=$1 build=$2 scratch=$3
shift 3
rm -rf "$scratch"
# The default build links MPI and more than the GPU bundle: size is not what this checks.
export MAX_MIB=1024 PROGRAMS="$*"
bash "$src/scripts/gpu-bundle.sh" assemble "$build" "$scratch/bundle"
bash "$src/scripts/gpu-bundle.sh" check "$scratch/bundle"
# Every program starts from the bundle with the bundle's path alone.
env -i LD_LIBRARY_PATH="$scratch/bundle/lib" "$scratch/bundle/bin/driveby" --version
victim=$(ls "$scratch/bundle/lib" | grep -m1 -E '^libtbb\.so') || { echo "no libtbb in the bundle" >&2; exit 1; }
rm "$scratch/bundle/lib/$victim"
if bash "$src/scripts/gpu-bundle.sh" check "$scratch/bundle" 2> "$scratch/check.err"; then
  echo "the check passed without $victim" >&2
  exit 1
fi
grep -q "$victim" "$scratch/check.err" || { echo "the check's failure does not name $victim:" >&2; cat "$scratch/check.err" >&2; exit 1; }
echo "closure complete; without $victim the check fails naming it"
rm -rf "$scratch"
