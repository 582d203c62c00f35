#!/usr/bin/env bash
# The GPU check rehearsed on a machine without a GPU (docs/gpu.md), as the
# device call will run it: a copy of the working tree as the device tool makes
# it (tracked and untracked-not-ignored files) plus the carried bundle alone,
# a fresh shell (env -i), and the system's copies of the bundle's libraries
# hidden (a private mount namespace binds /dev/null over each, and an empty
# folder over /usr/local/cuda; needs root and unshare). The GPU tests skip,
# the CPU half of each comparison and the CPU baseline run.
#
#   scripts/gpu-bundle.sh && scripts/gpu-rehearse.sh [DIR]   # DIR: /tmp/driveby-gpu-rehearsal
#
# Environment: BUNDLE (build-gpu-bundle), and what gpu-check.sh reads
# (LANES, DEADLINE, STEP_TIMEOUT, GLIBC_FROM_BUNDLE) passed on. Results: DIR/out (gpu-check's
# $OUT) and DIR/rehearsal.log.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
BUNDLE=${BUNDLE:-$ROOT/build-gpu-bundle}
DIR=${1:-/tmp/driveby-gpu-rehearsal}
[[ -x $BUNDLE/bin/driveby ]] || { echo "gpu-rehearse: no bundle at $BUNDLE (scripts/gpu-bundle.sh)" >&2; exit 1; }
rm -rf "$DIR"
mkdir -p "$DIR/repo" "$DIR/out"
DIR=$(cd "$DIR" && pwd)
git ls-files -co --exclude-standard -z | tar --null -T - --ignore-failed-read -cf - 2> /dev/null | tar -xf - -C "$DIR/repo"
cp -r "$BUNDLE" "$DIR/repo/$(basename "$BUNDLE")"

# The system's copies of the bundle's libraries, except those the shell's own
# tools load (bash, coreutils, grep, sed, ...: the GPU machine has its own).
tools=(bash env timeout tee grep sed awk cmp find du sort tar getconf ldconfig strip objdump sha256sum uname nproc ldd)
keep=$(for t in "${tools[@]}"; do p=$(command -v "$t" || true); [[ -n $p ]] && { ldd "$(readlink -f "$p")" 2> /dev/null || true; }; done |
       sed -nE 's/.*=> (\/[^ ]+).*/\1/p' | xargs -r readlink -f | sort -u)
hide=()
kept=()
for lib in "$BUNDLE"/lib/*; do
  name=$(basename "$lib")
  for p in $(ldconfig -p | awk -v n="$name" '$1 == n {print $NF}') /usr/local/cuda/lib64/"$name" /usr/local/cuda/targets/*/lib/"$name"; do
    [[ -e $p ]] || continue
    real=$(readlink -f "$p")
    if grep -qxF "$real" <<< "$keep"; then
      kept+=("$name")
    else
      hide+=("$real")
    fi
  done
done
mapfile -t hide < <(printf '%s\n' "${hide[@]}" | sort -u)
mapfile -t kept < <(printf '%s\n' "${kept[@]}" | sort -u)
{
  echo "rehearsal $(date -u +%Y-%m-%dT%H:%M:%SZ): $DIR/repo, bundle $(du -sm "$DIR/repo/$(basename "$BUNDLE")" | cut -f1) MiB"
  echo "hidden: ${#hide[@]} system files: ${hide[*]}"
  echo "not hidden (the shell's tools load them): ${kept[*]:-none}"
} | tee "$DIR/rehearsal.log"

printf '%s\n' "${hide[@]}" > "$DIR/hidden.txt"
inner=$(cat << 'EOF'
set -euo pipefail
while read -r f; do mount --bind /dev/null "$f"; done < "$DIR/hidden.txt"
[[ -d /usr/local/cuda ]] && mount -t tmpfs none /usr/local/cuda
# The hiding works: without the bundle's path its program does not start.
if env -i PATH=/usr/bin:/bin "$DIR/repo/$BNAME/bin/driveby" --version > /dev/null 2>&1; then
  echo "rehearsal: driveby starts without the bundle's libraries: nothing was hidden" >&2
  exit 1
fi
echo "hidden: driveby does not start without the bundle's libraries (as wanted)"
cd "$DIR/repo"
t0=$(date +%s)
rc=0
env -i PATH=/usr/bin:/bin HOME="$HOME" OUT="$DIR/out" ${LANES:+LANES="$LANES"} ${DEADLINE:+DEADLINE="$DEADLINE"} \
  ${STEP_TIMEOUT:+STEP_TIMEOUT="$STEP_TIMEOUT"} ${GLIBC_FROM_BUNDLE:+GLIBC_FROM_BUNDLE="$GLIBC_FROM_BUNDLE"} \
  bash scripts/gpu-check.sh || rc=$?
echo "rehearsal: gpu-check.sh exited $rc after $(($(date +%s) - t0)) s (wall)"
EOF
)
DIR=$DIR BNAME=$(basename "$BUNDLE") unshare -m --propagation private bash -c "$inner" 2>&1 | tee -a "$DIR/rehearsal.log"
