#!/usr/bin/env bash
# Installs driveby's build and test dependencies from Debian 12's packages
# (as root, or through sudo when not root). Only missing packages are fetched.
set -euo pipefail
packages=(
  cmake g++ make pkg-config
  libeigen3-dev libtbb-dev libxsimd-dev libfftw3-dev librandom123-dev
  libcli11-dev libtoml11-dev nlohmann-json3-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  python3 python3-numpy python3-matplotlib
  libopenmpi-dev openmpi-bin
  libhdf5-dev python3-h5py
  pybind11-dev python3-dev python3-pandas python3-pytest
  python3-venv python3-tqdm python3-xarray python3-h5netcdf jupyter-nbconvert python3-ipykernel
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  echo "installing: ${missing[*]}"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
