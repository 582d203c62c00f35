#!/usr/bin/env bash
# The GPU backend's check on a machine with an NVIDIA GPU (docs/gpu.md), in a
# few minutes: configure and build Release with CUDA (only what it runs),
# run the GPU tests, compare `driveby study` on examples/quickstart.toml on
# the CPU and the GPU (samples.csv and crossings.csv must be identical on a
# CPU with a fused lane kernel, AVX2 or AVX-512), and benchmark the paper
# model on the GPU at 1k / 4k / 16k lanes (the quickstart run on the CPU gives
# the CPU's crossings/s on the same machine). Everything it produces goes to
# $OUT (default ./gpu-check-out): logs, CSV, JSON, and summary.txt.
#
#   scripts/gpu-check.sh                  # from anywhere; builds into build-gpu/
#   OUT=/tmp/o LANES="1024 4096" JOBS=16 STEP_TIMEOUT=300 DEADLINE=900 scripts/gpu-check.sh
#
# Exit status: 0 when every step passed, 1 otherwise (the later steps still
# run where they can, so one run gives every number). Every step runs under
# a timeout, and none runs past DEADLINE seconds from the start (default 570:
# the whole check fits a 10-minute slot; what did not fit is named).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
OUT=${OUT:-$ROOT/gpu-check-out}
mkdir -p "$OUT"
OUT=$(cd "$OUT" && pwd)
BUILD=${BUILD:-$ROOT/build-gpu}
JOBS=${JOBS:-16}
LANES=${LANES:-"1024 4096 16384"}
STEP_TIMEOUT=${STEP_TIMEOUT:-420}  # seconds per step at most
DEADLINE=${DEADLINE:-570}          # seconds from the start by which every step has ended (a 10-minute slot)
export PATH="$PATH:/usr/local/cuda/bin"
exec > >(tee -a "$OUT/gpu-check.log") 2>&1

failures=0
start=$(date +%s)
say() { printf '[gpu-check %4ds] %s\n' "$(($(date +%s) - start))" "$*"; }
summary() { echo "$*" | tee -a "$OUT/summary.txt"; }
# run NAME CMD...: the command under a timeout, its output in $OUT/NAME.log
run() {
  local name=$1
  shift
  local left=$((DEADLINE - ($(date +%s) - start)))
  local limit=$((left < STEP_TIMEOUT ? left : STEP_TIMEOUT))
  if ((limit < 20)); then
    say "$name: not run (past the ${DEADLINE} s deadline; DEADLINE=... to allow more)"
    echo "not run: past the ${DEADLINE} s deadline" > "$OUT/$name.log"
    failures=$((failures + 1))
    return 124
  fi
  say "$name (at most $limit s): $*"
  local rc=0
  timeout "$limit" "$@" > "$OUT/$name.log" 2>&1 || rc=$?
  if [[ $rc == 0 ]]; then
    say "$name: ok"
    return 0
  fi
  say "$name: FAILED (exit $rc; last lines of $OUT/$name.log follow)"
  tail -n 30 "$OUT/$name.log" || true
  failures=$((failures + 1))
  return $rc
}

: > "$OUT/summary.txt"
summary "gpu-check $(date -u +%Y-%m-%dT%H:%M:%SZ) commit $(git rev-parse --short HEAD 2>/dev/null || echo '?')"
{ nvidia-smi || echo "nvidia-smi: not available"; } > "$OUT/nvidia-smi.txt" 2>&1
summary "GPU: $(nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader 2>/dev/null || echo none)"
summary "CPU: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ *//') x $(nproc)"
summary "nvcc: $(nvcc --version 2>/dev/null | tail -n 1 || echo none)"

# ---- configure + build: the command line, the kernel tests, the benchmark ----
launcher=()
command -v ccache > /dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_CUDA_COMPILER_LAUNCHER=ccache)
if ! run configure cmake -S . -B "$BUILD" -DCMAKE_BUILD_TYPE=Release -DDRIVEBY_CUDA=ON "${launcher[@]}"; then
  summary "configure: FAILED (see configure.log)"
  exit 1
fi
if ! run build cmake --build "$BUILD" -j "$JOBS" --target driveby test_kernels bench_montecarlo; then
  summary "build: FAILED (see build.log)"
  exit 1
fi
BIN=$BUILD/bin

# ---- the GPU tests (they skip without a device: a skip counts as a failure here) ----
if run gpu-tests "$BIN/test_kernels" --gtest_filter='CudaBackend*:*PortableStep*' \
     --gtest_output="json:$OUT/gpu-tests.json"; then
  if grep -q '\[  SKIPPED \]' "$OUT/gpu-tests.log"; then
    summary "gpu tests: SKIPPED some (no device?): $(grep -m1 -A1 'Skipped' "$OUT/gpu-tests.log" | tail -n 1)"
    failures=$((failures + 1))
  else
    summary "gpu tests: passed ($(grep -c '\[       OK \]' "$OUT/gpu-tests.log") tests)"
  fi
else
  summary "gpu tests: FAILED (see gpu-tests.log)"
fi

# ---- quickstart on the CPU and on the GPU: the same bytes ----
rm -rf "$OUT/quickstart-cpu" "$OUT/quickstart-cuda"
cpu_ok=0
gpu_ok=0
run quickstart-cpu "$BIN/driveby" study examples/quickstart.toml --out "$OUT/quickstart-cpu" --device cpu && cpu_ok=1
run quickstart-cuda "$BIN/driveby" study examples/quickstart.toml --out "$OUT/quickstart-cuda" --device cuda && gpu_ok=1
if [[ $cpu_ok == 1 && $gpu_ok == 1 ]]; then
  for f in samples.csv crossings.csv; do
    if cmp "$OUT/quickstart-cpu/$f" "$OUT/quickstart-cuda/$f" > "$OUT/quickstart-cmp-$f.txt" 2>&1; then
      summary "quickstart $f: identical on the CPU and the GPU"
    else
      summary "quickstart $f: DIFFERS ($(cat "$OUT/quickstart-cmp-$f.txt")); the CPU kernel was $(grep -m1 -o '"instruction_set": "[a-z0-9]*"' "$OUT/quickstart-cpu/study.json")"
      failures=$((failures + 1))
    fi
  done
else
  summary "quickstart: FAILED (cpu ok=$cpu_ok, cuda ok=$gpu_ok; see quickstart-*.log)"
fi
for d in cpu cuda; do
  [[ -f $OUT/quickstart-$d/study.json ]] || continue
  summary "quickstart ($d): $(/usr/bin/python3 -c "import json,sys; r=json.load(open(sys.argv[1]))['runs'][-1]; print(r.get('wall_seconds', '?'), 's,', r.get('crossings_per_second', '?'), 'crossings/s,', r.get('device', '?'), r.get('instruction_set', '?'), r.get('threads', '?'), 'threads')" "$OUT/quickstart-$d/study.json" 2>/dev/null || echo '?')"
done

# ---- benchmarks: the paper model on the GPU, one program run per lane count
# (the solver alone, then the study with MFCC + DI), each under its own
# timeout, until the deadline: a batch's host set-up is serial and grows
# with its lanes (docs/gpu.md), so the largest may not fit ----
for l in $LANES; do
  for b in Solver Study; do
    log="$OUT/bench-cuda-$b-$l.log"
    if run "bench-cuda-$b-$l" "$BIN/bench_montecarlo" --benchmark_filter="^BM_Cuda$b/lanes:$l/" \
         --benchmark_out="$OUT/bench-cuda-$b-$l.json" --benchmark_out_format=json --benchmark_counters_tabular=true; then
      if grep -qE '^BM_Cuda.*(ERROR|SKIPPED)|Failed to match' "$log" || ! grep -qE '^BM_Cuda' "$log"; then
        summary "BM_Cuda$b lanes $l: no result: $(grep -m1 -E 'ERROR|SKIPPED|Failed to match' "$log" || echo 'no output')"
        failures=$((failures + 1))
      else
        grep -E '^(Benchmark|BM_Cuda)' "$log" | tee -a "$OUT/summary.txt" || true
      fi
    else
      summary "BM_Cuda$b lanes $l: FAILED (see bench-cuda-$b-$l.log)"
    fi
  done
done
cp "$BUILD/CMakeCache.txt" "$OUT/CMakeCache.txt" 2>/dev/null || true
summary "done in $(($(date +%s) - start)) s, $failures failure(s); results in $OUT"
[[ $failures == 0 ]]
