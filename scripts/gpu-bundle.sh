#!/usr/bin/env bash
# The GPU check's carried folder (docs/gpu.md): the GPU machine has nvcc,
# CMake and ninja but none of driveby's libraries and no network, so the
# programs scripts/gpu-check.sh runs are built here, with CUDA (sm_90 machine
# code + PTX; MPI and Python off), and gathered with every shared library they
# load into one folder, which the device call carries beside the working tree.
#
#   scripts/gpu-bundle.sh                      # build into build-cuda/, bundle into build-gpu-bundle/
#   scripts/gpu-bundle.sh assemble FROM TO     # bundle the programs of build tree FROM into TO (no build)
#   scripts/gpu-bundle.sh check DIR            # DIR's programs load only DIR's libraries (plus the host's C
#                                              # library and NVIDIA driver): exit 0, else 1 naming what not
#                                              # (CHECK_LOADER=DIR/glibc/ld-linux-x86-64.so.2: through that loader)
#
# Environment: BUILD (build-cuda), BUNDLE (build-gpu-bundle), JOBS (2),
# MAX_MIB (64: the device call's carry limit), PROGRAMS.
#
# The libraries are those `ldd` resolves for each program, copied under their
# sonames into DIR/lib, except the host's own: the C library and its loader
# (glibc's parts, which must match each other and the kernel's loader) and
# the driver's libcuda, which the CUDA runtime opens at run time (no program
# links it). glibc is backward compatible, so the bundle runs on a host whose
# glibc is at least the newest symbol version the bundle asks for: the
# manifest names it (glibc_min), gpu-check.sh compares it with the host's,
# and on an older host runs the programs through the bundle's own copy of
# glibc (DIR/glibc, kept off the library path otherwise).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
# PROGRAMS (space-separated) overrides the programs (tests/gpu_bundle_closure.sh).
read -r -a PROGRAMS <<< "${PROGRAMS:-driveby test_kernels bench_montecarlo}"
# glibc's parts and the driver: what the host provides (ldd's names).
HOST_LIBS='^(linux-vdso\.so|linux-gate\.so|ld-linux[-a-z0-9_]*\.so|libc\.so|libm\.so|libmvec\.so|libpthread\.so|libdl\.so|librt\.so|libutil\.so|libresolv\.so|libanl\.so|libnsl\.so|libnss_[a-z]+\.so|libcuda\.so|libnvidia-[a-z-]+\.so)'

# check DIR: every program's and library's dependency resolves into DIR/lib
# or is one of the host's, under DIR's LD_LIBRARY_PATH alone.
check() {
  local dir lib
  dir=$(cd "$1" && pwd)
  lib=$(cd "$dir/lib" && pwd -P)
  local bad=0 f line name path
  local re_found='^[[:space:]]*([^ ]+) => ([^ ]+)' re_loader='^[[:space:]]*(/[^ ]+) \(0x'
  for f in "$dir"/bin/* "$dir"/lib/*; do
    [[ -f $f ]] || continue
    # "libx.so.1 => /path/libx.so.1 (0x...)", "libx.so.1 => not found", "/lib64/ld-linux-x86-64.so.2 (0x...)"
    while IFS= read -r line; do
      if [[ $line =~ $re_found ]]; then
        name=${BASH_REMATCH[1]##*/} path=${BASH_REMATCH[2]}
      elif [[ $line =~ $re_loader ]]; then
        name=${BASH_REMATCH[1]##*/} path=${BASH_REMATCH[1]}
      elif [[ $line =~ (linux-vdso|linux-gate)\.so|not\ a\ dynamic\ executable|statically\ linked || -z ${line//[[:space:]]/} ]]; then
        continue
      else
        echo "check: ${f##*/}: $line" >&2  # e.g. a version the host's C library lacks
        bad=1
        continue
      fi
      [[ $name =~ $HOST_LIBS ]] && continue
      if [[ $path == not ]]; then
        echo "check: ${f##*/} needs $name: not found" >&2
        bad=1
      elif [[ ${path%/*} != "$dir/lib" && ${path%/*} != "$lib" ]]; then
        echo "check: ${f##*/} loads $name from $path, outside the bundle" >&2
        bad=1
      fi
    done < <(if [[ -n ${CHECK_LOADER:-} ]]; then  # the bundle's own glibc (gpu-check.sh on an older host)
               env -i "$CHECK_LOADER" --library-path "$dir/lib:$dir/glibc" --list "$f" 2>&1
             else
               env -i LD_LIBRARY_PATH="$dir/lib" /usr/bin/ldd "$f" 2>&1
             fi)
  done
  local mib
  mib=$(du -sm "$dir" | cut -f1)
  if ((mib > ${MAX_MIB:-64})); then
    echo "check: $dir is $mib MiB, over ${MAX_MIB:-64} MiB" >&2
    bad=1
  fi
  if ((bad)); then
    echo "check: $dir: FAILED" >&2
    return 1
  fi
  echo "check: $dir: every program and library loads only the bundle's libraries and the host's C library ($mib MiB)"
}

# assemble FROM TO: TO/bin (the programs, stripped), TO/lib (their libraries),
# TO/examples, TO/MANIFEST.txt.
assemble() {
  local from to
  from=$(cd "$1" && pwd)
  to=$2
  rm -rf "$to"
  mkdir -p "$to/bin" "$to/lib"
  to=$(cd "$to" && pwd)
  local p lib
  for p in "${PROGRAMS[@]}"; do
    [[ -x $from/bin/$p ]] || { echo "assemble: $from/bin/$p: not built" >&2; return 1; }
    cp "$from/bin/$p" "$to/bin/$p"
    strip --strip-unneeded "$to/bin/$p"
  done
  # ldd lists the whole closure of each program; copy each library under the
  # name the loader looks for (its soname), the file itself, not a link.
  for p in "${PROGRAMS[@]}"; do
    env -i /usr/bin/ldd "$to/bin/$p" | sed -nE 's/^[[:space:]]*([^ ]+) => (\/[^ ]+) .*/\1 \2/p'
  done | sort -u | while read -r name lib; do
    if [[ ! $name =~ $HOST_LIBS && ! -f $to/lib/$name ]]; then
      cp -L "$lib" "$to/lib/$name"
      strip --strip-unneeded "$to/lib/$name"
    fi
  done
  # glibc itself, apart (not on the library path): gpu-check.sh starts the
  # programs through this loader only on a host whose glibc is older than
  # the bundle asks for (glibc_min below); the driver's libcuda, built for
  # old glibcs, then runs on this one.
  mkdir -p "$to/glibc"
  for p in "${PROGRAMS[@]}"; do
    env -i /usr/bin/ldd "$to/bin/$p" | sed -nE 's/^[[:space:]]*([^ ]+ => )?(\/[^ ]+) \(0x.*/\2/p'
  done | sort -u | while read -r lib; do
    if [[ ${lib##*/} =~ $HOST_LIBS && ! ${lib##*/} =~ ^libcuda ]]; then cp -L "$lib" "$to/glibc/${lib##*/}"; fi
  done
  cp -r "$ROOT/examples" "$to/examples"
  local glibc
  glibc=$(objdump -T "$to"/bin/* "$to"/lib/* 2>/dev/null | grep -oE 'GLIBC_[0-9]+\.[0-9]+' | sort -u -t. -k1,1 -k2,2n |
          sed 's/GLIBC_//' | sort -t. -k1,1n -k2,2n | tail -n 1)
  {
    echo "driveby GPU check bundle (scripts/gpu-bundle.sh; docs/gpu.md)"
    echo "built: $(date -u +%Y-%m-%dT%H:%M:%SZ) on $(uname -n), from $from"
    echo "commit: $(git -C "$ROOT" rev-parse HEAD 2>/dev/null || echo unknown)$(
      [[ -n $(git -C "$ROOT" status --porcelain --untracked-files=no 2>/dev/null) ]] && echo ' (with uncommitted changes)')"
    echo "glibc_min: ${glibc:-unknown}"
    grep -E '^(CMAKE_BUILD_TYPE|DRIVEBY_[A-Z]+|CMAKE_CUDA_ARCHITECTURES|CMAKE_CUDA_COMPILER|CMAKE_CXX_COMPILER|CMAKE_POSITION_INDEPENDENT_CODE):' \
      "$from/CMakeCache.txt" 2>/dev/null || true
    local nvcc
    nvcc=$(grep -E '^CMAKE_CUDA_COMPILER:' "$from/CMakeCache.txt" 2> /dev/null | cut -d= -f2-)
    echo "nvcc: $([[ -x $nvcc ]] && "$nvcc" --version | tail -n 2 | tr '\n' ' ')"
    echo "files:"
    (cd "$to" && find bin lib glibc -type f | sort | xargs sha256sum)
  } > "$to/MANIFEST.txt"
  echo "assemble: $to: ${#PROGRAMS[@]} programs, $(find "$to/lib" -type f | wc -l) libraries, $(du -sm "$to" | cut -f1) MiB"
}

build() {
  local build=${BUILD:-$ROOT/build-cuda} bundle=${BUNDLE:-$ROOT/build-gpu-bundle}
  local nvcc
  nvcc=$(command -v nvcc || echo /usr/local/cuda/bin/nvcc)
  [[ -x $nvcc ]] || { echo "gpu-bundle: no nvcc (PATH or /usr/local/cuda/bin)" >&2; return 1; }
  local launcher=()
  command -v ccache > /dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_CUDA_COMPILER_LAUNCHER=ccache)
  # Position-independent code as in the default build (its Python module
  # turns it on), so that the kernels' objects are the same (and cached).
  mkdir -p "$build"
  cmake -S "$ROOT" -B "$build" -DCMAKE_BUILD_TYPE=Release -DDRIVEBY_NATIVE=OFF -DDRIVEBY_CUDA=ON \
    -DCMAKE_CUDA_COMPILER="$nvcc" -DCMAKE_CUDA_ARCHITECTURES="90-real;90-virtual" -DDRIVEBY_MPI=OFF \
    -DDRIVEBY_PYTHON=OFF -DCMAKE_POSITION_INDEPENDENT_CODE=ON "${launcher[@]}" > "$build/gpu-bundle.log" 2>&1 ||
    { tail -n 40 "$build/gpu-bundle.log"; return 1; }
  cmake --build "$build" -j "${JOBS:-2}" --target "${PROGRAMS[@]}" >> "$build/gpu-bundle.log" 2>&1 ||
    { tail -n 60 "$build/gpu-bundle.log"; return 1; }
  assemble "$build" "$bundle"
  check "$bundle"
}

case ${1:-build} in
  build) build ;;
  assemble) assemble "$2" "$3" ;;
  check) check "$2" ;;
  *) echo "usage: $0 [build | assemble FROM TO | check DIR]" >&2; exit 2 ;;
esac
