#!/usr/bin/env bash
# The GPU backend's check on a machine with an NVIDIA GPU (docs/gpu.md), in a
# few minutes: run the GPU tests, compare `driveby study` on
# examples/quickstart.toml and `driveby simulate` on examples/paper_144kmh.toml
# on the CPU and the GPU (the outputs must be identical on a CPU with a fused
# lane kernel, AVX2 or AVX-512), and benchmark the paper model on the GPU at
# 1k / 4k / 16k lanes with the CPU baseline of the same programs on the same
# machine. Everything it produces goes to $OUT (default ./gpu-check-out):
# summary.txt, one log per step, steps.csv (when each ran), the benchmarks'
# JSON, the CPU and GPU outputs, nvidia-smi.txt and gpu-trace.csv (the GPU's
# utilisation and memory every 0.5 s, to lay beside steps.csv).
#
# The programs come from the carried bundle (scripts/gpu-bundle.sh builds it
# on a machine with the libraries: the GPU machine has none), run with the
# bundle's libraries first on LD_LIBRARY_PATH; nothing is built. Without a
# bundle it configures and builds Release with CUDA into build-gpu/ (a GPU
# machine that has driveby's dependencies).
#
#   OUT=/tmp/o scripts/gpu-check.sh       # from anywhere; BUNDLE=build-gpu-bundle by default
#   OUT=/tmp/o LANES="1024 4096" STEP_TIMEOUT=300 DEADLINE=400 scripts/gpu-check.sh
#   GLIBC_FROM_BUNDLE=1 scripts/gpu-check.sh   # the bundle's glibc even where the host's would do
#
# Exit status: 0 when every step passed, 1 otherwise (the later steps still
# run where they can, so one run gives every number). Every step runs under
# a timeout, and none runs past DEADLINE seconds from the start (default 400:
# with the machine's start the check and a rerun fit a 15-minute GPU
# session; what did not fit is named).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
OUT=${OUT:-$ROOT/gpu-check-out}
mkdir -p "$OUT"
OUT=$(cd "$OUT" && pwd)
BUNDLE=${BUNDLE:-$ROOT/build-gpu-bundle}
BUILD=${BUILD:-$ROOT/build-gpu}
JOBS=${JOBS:-$(nproc)}
LANES=${LANES:-"1024 4096 16384"}
STEP_TIMEOUT=${STEP_TIMEOUT:-240}  # seconds per step at most
DEADLINE=${DEADLINE:-400}          # seconds from the start by which every step has ended
export PATH="$PATH:/usr/local/cuda/bin"
exec > >(tee -a "$OUT/gpu-check.log") 2>&1

failures=0
start=$(date +%s)
say() { printf '[gpu-check %4ds] %s\n' "$(($(date +%s) - start))" "$*"; }
summary() { echo "$*" | tee -a "$OUT/summary.txt"; }
echo "step,start_unix_s,end_unix_s,exit" > "$OUT/steps.csv"
# run NAME CMD...: the command under a timeout, its output in $OUT/NAME.log
run() {
  local name=$1
  shift
  local left=$((DEADLINE - ($(date +%s) - start)))
  local limit=$((left < STEP_TIMEOUT ? left : STEP_TIMEOUT))
  if ((limit < 15)); then
    say "$name: not run (past the ${DEADLINE} s deadline; DEADLINE=... to allow more)"
    echo "not run: past the ${DEADLINE} s deadline" > "$OUT/$name.log"
    summary "$name: NOT RUN (past the ${DEADLINE} s deadline)"
    failures=$((failures + 1))
    return 124
  fi
  say "$name (at most $limit s): $*"
  local rc=0 t0
  t0=$(date +%s.%N)
  timeout -k 5 "$limit" "$@" > "$OUT/$name.log" 2>&1 || rc=$?
  echo "$name,$t0,$(date +%s.%N),$rc" >> "$OUT/steps.csv"
  if [[ $rc == 0 ]]; then
    say "$name: ok"
    return 0
  fi
  say "$name: FAILED (exit $rc; last lines of $OUT/$name.log follow)"
  tail -n 30 "$OUT/$name.log" || true
  failures=$((failures + 1))
  return $rc
}
# json_field FILE KEY: the last "KEY": value of a JSON file (no Python needed).
json_field() { grep -oE "\"$2\": *(\"[^\"]*\"|[-0-9.eE+]+)" "$1" 2> /dev/null | tail -n 1 | sed -E 's/^[^:]*: *"?//; s/"$//'; }

: > "$OUT/summary.txt"
summary "gpu-check $(date -u +%Y-%m-%dT%H:%M:%SZ) on $(uname -n)"
{ nvidia-smi || echo "nvidia-smi: not available"; } > "$OUT/nvidia-smi.txt" 2>&1
summary "GPU: $(nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader 2>/dev/null || echo none)"
summary "driver's CUDA: $(grep -oE 'CUDA Version: *[0-9.]+' "$OUT/nvidia-smi.txt" | sed 's/.*: *//' || echo none)"
summary "CPU: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ *//') x $(nproc), $(uname -m) (the bundle: x86_64)"
summary "host glibc: $(getconf GNU_LIBC_VERSION 2>/dev/null | sed 's/glibc //' || echo '?'); libcuda: $(ldconfig -p 2>/dev/null | grep -m1 -oE '/[^ ]*libcuda\.so\.1$' || echo 'not in ldconfig')"

# ---- the programs: the carried bundle, else a build here ----
RUN=()  # what starts a program: nothing, or the bundle's own loader
if [[ -x $BUNDLE/bin/driveby ]]; then
  BIN=$BUNDLE/bin
  # The bundle's libraries first; the host's path after them (where some
  # container images keep the driver's libcuda).
  export LD_LIBRARY_PATH="$BUNDLE/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
  EXAMPLES=$BUNDLE/examples
  sed -n '1,/^files:/p' "$BUNDLE/MANIFEST.txt" > "$OUT/bundle-manifest.txt" || true
  summary "bundle: $BUNDLE, $(grep -m1 '^commit:' "$BUNDLE/MANIFEST.txt" || echo 'commit: ?'), $(du -sm "$BUNDLE" | cut -f1) MiB"
  summary "bundle's nvcc: $(grep -m1 '^nvcc:' "$BUNDLE/MANIFEST.txt" | cut -d: -f2- | sed 's/^ *//')"
  need=$(grep -m1 '^glibc_min:' "$BUNDLE/MANIFEST.txt" | awk '{print $2}')
  have=$(getconf GNU_LIBC_VERSION 2>/dev/null | awk '{print $2}')
  if [[ ${GLIBC_FROM_BUNDLE:-0} == 1 ||
        ( -n $need && -n $have && $(printf '%s\n%s\n' "$need" "$have" | sort -t. -k1,1n -k2,2n | head -n 1) != "$need" ) ]]; then
    # An older host glibc than the bundle's programs ask for: start them
    # through the bundle's loader and glibc (the driver's libcuda is found
    # where the host's ldconfig keeps it).
    loader=$BUNDLE/glibc/ld-linux-x86-64.so.2
    cuda_dir=$(ldconfig -p 2>/dev/null | grep -m1 -oE '/[^ ]*libcuda\.so\.1$' | xargs -r dirname || true)
    RUN=("$loader" --library-path "$BUNDLE/lib:$BUNDLE/glibc${LD_LIBRARY_PATH#"$BUNDLE/lib"}${cuda_dir:+:$cuda_dir}")
    export CHECK_LOADER=$loader
    summary "host glibc ${have:-?}, the bundle's programs ask for ${need:-?}: they run through the bundle's glibc ($loader)"
  fi
  if ! run bundle-check bash scripts/gpu-bundle.sh check "$BUNDLE"; then
    summary "bundle-check: FAILED (see bundle-check.log): a library is missing or loads from the host"
  fi
else
  summary "no bundle at $BUNDLE: building into $BUILD"
  launcher=()
  command -v ccache > /dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_CUDA_COMPILER_LAUNCHER=ccache)
  if ! run configure cmake -S . -B "$BUILD" -DCMAKE_BUILD_TYPE=Release -DDRIVEBY_CUDA=ON -DDRIVEBY_MPI=OFF \
       -DDRIVEBY_PYTHON=OFF "${launcher[@]}"; then
    summary "configure: FAILED (see configure.log)"
    exit 1
  fi
  if ! run build cmake --build "$BUILD" -j "$JOBS" --target driveby test_kernels bench_montecarlo; then
    summary "build: FAILED (see build.log)"
    exit 1
  fi
  BIN=$BUILD/bin
  EXAMPLES=$ROOT/examples
  cp "$BUILD/CMakeCache.txt" "$OUT/CMakeCache.txt" 2>/dev/null || true
fi

# The GPU's utilisation and memory over the whole check.
trace_pid=""
if command -v nvidia-smi > /dev/null && nvidia-smi -L > /dev/null 2>&1; then
  nvidia-smi --query-gpu=timestamp,utilization.gpu,utilization.memory,memory.used,power.draw --format=csv,nounits \
    -lms 500 > "$OUT/gpu-trace.csv" 2>&1 &
  trace_pid=$!
fi
stop_trace() {
  if [[ -n $trace_pid ]]; then
    kill "$trace_pid" 2> /dev/null || true
    wait "$trace_pid" 2> /dev/null || true
    trace_pid=""
  fi
}
trap stop_trace EXIT

# ---- the GPU tests. Without a device they skip (a failure of this check);
# with one, only the no-device test skips ----
if run gpu-tests "${RUN[@]}" "$BIN/test_kernels" --gtest_filter='CudaBackend*:*PortableStep*' \
     --gtest_output="json:$OUT/gpu-tests.json"; then
  skipped=$(grep -E '^\[  SKIPPED \] [^ ]+\.[^ ]+' "$OUT/gpu-tests.log" | awk '{print $4}' | sort -u |
            grep -vx 'CudaBackend.WithoutADeviceSaysWhyAndRefusesToRun' || true)
  if [[ -n $skipped ]]; then
    summary "gpu tests: SKIPPED $(wc -l <<< "$skipped") ($(tr '\n' ' ' <<< "$skipped")): $(grep -m1 -B1 '^\[  SKIPPED \]' "$OUT/gpu-tests.log" | head -n 1)"
    failures=$((failures + 1))
  else
    summary "gpu tests: passed ($(grep -c '^\[       OK \]' "$OUT/gpu-tests.log") tests)"
  fi
else
  summary "gpu tests: FAILED (see gpu-tests.log)"
fi

# ---- CPU and GPU: the same bytes ----
# same NAME DIR_CPU DIR_GPU FILE...: cmp of each file, in the summary.
same() {
  local name=$1 a=$2 b=$3 f meta
  shift 3
  meta=$(ls "$a"/study.json "$a"/run.json 2> /dev/null | head -n 1)
  for f in "$@"; do
    if cmp "$a/$f" "$b/$f" > "$OUT/$name-cmp-$f.txt" 2>&1; then
      summary "$name $f: identical on the CPU and the GPU ($(wc -c < "$a/$f") bytes)"
    else
      summary "$name $f: DIFFERS ($(head -c 300 "$OUT/$name-cmp-$f.txt")); the CPU kernel was $(json_field "$meta" instruction_set)"
      failures=$((failures + 1))
    fi
  done
}
rm -rf "$OUT"/quickstart-{cpu,cuda} "$OUT"/simulate-{cpu,cuda}
ok_cpu=0 ok_gpu=0
run quickstart-cpu "${RUN[@]}" "$BIN/driveby" study "$EXAMPLES/quickstart.toml" --out "$OUT/quickstart-cpu" --device cpu && ok_cpu=1
run quickstart-cuda "${RUN[@]}" "$BIN/driveby" study "$EXAMPLES/quickstart.toml" --out "$OUT/quickstart-cuda" --device cuda && ok_gpu=1
if [[ $ok_cpu == 1 && $ok_gpu == 1 ]]; then
  same quickstart "$OUT/quickstart-cpu" "$OUT/quickstart-cuda" samples.csv crossings.csv
else
  summary "quickstart: FAILED (cpu ok=$ok_cpu, cuda ok=$ok_gpu; see quickstart-*.log)"
fi
for d in cpu cuda; do
  j=$OUT/quickstart-$d/study.json
  [[ -f $j ]] || continue
  summary "quickstart ($d): $(json_field "$j" wall_seconds) s, $(json_field "$j" crossings_per_second) crossings/s, device $(json_field "$j" device), $(json_field "$j" instruction_set), $(json_field "$j" threads) threads"
done
# One crossing of the paper model, `[simulation] device` on each side.
sed 's/^\[simulation\]$/[simulation]\ndevice = "cuda"/' "$EXAMPLES/paper_144kmh.toml" > "$OUT/paper_144kmh_cuda.toml"
ok_cpu=0 ok_gpu=0
run simulate-cpu "${RUN[@]}" "$BIN/driveby" simulate "$EXAMPLES/paper_144kmh.toml" --out "$OUT/simulate-cpu" && ok_cpu=1
run simulate-cuda "${RUN[@]}" "$BIN/driveby" simulate "$OUT/paper_144kmh_cuda.toml" --out "$OUT/simulate-cuda" && ok_gpu=1
if [[ $ok_cpu == 1 && $ok_gpu == 1 ]]; then
  mapfile -t files < <(cd "$OUT/simulate-cpu" && find . -maxdepth 1 -type f -name '*.csv' -printf '%f\n' | sort)
  same simulate "$OUT/simulate-cpu" "$OUT/simulate-cuda" "${files[@]}"
else
  summary "simulate: FAILED (cpu ok=$ok_cpu, cuda ok=$ok_gpu; see simulate-*.log)"
fi

# ---- benchmarks, one program run each, under its own timeout, until the
# deadline. First the CPU baseline of the same build (the paper study with
# MFCC + DI at 16 lanes on 1 and 2 threads, the 2-core machine of
# docs/performance.md, and on every core), then the GPU from the fewest
# lanes: the solver alone (set-up, device loop and its parts: setup_s,
# upload_s, kernel_s, copy_s, records_s), then the study with features ----
bench() {  # bench NAME FILTER
  local name=$1 filter=$2 log=$OUT/$1.log
  if run "$name" "${RUN[@]}" "$BIN/bench_montecarlo" --benchmark_filter="$filter" --benchmark_out="$OUT/$name.json" \
       --benchmark_out_format=json --benchmark_counters_tabular=true; then
    if grep -qE '^BM_.*(ERROR|SKIPPED)|Failed to match' "$log" || ! grep -qE '^BM_' "$log"; then
      summary "$name: no result: $(grep -m1 -E 'ERROR|SKIPPED|Failed to match' "$log" || echo 'no output')"
      failures=$((failures + 1))
    else
      grep -E '^(Benchmark|BM_)' "$log" | tee -a "$OUT/summary.txt" || true
    fi
  else
    summary "$name: FAILED (see $name.log)"
  fi
}
bench bench-cpu '^BM_StudyCrossings/lanes:16/threads:[12]/|^BM_CpuStudy/'
for l in $LANES; do
  for b in Solver Study; do
    bench "bench-cuda-$b-$l" "^BM_Cuda$b/lanes:$l/"
  done
done
stop_trace
summary "done in $(($(date +%s) - start)) s, $failures failure(s); results in $OUT"
[[ $failures == 0 ]]
