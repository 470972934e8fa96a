#!/usr/bin/env bash
# Installs the Debian packages slipbench needs, only those that are missing.
# Idempotent and quiet when everything is present (the usual case after the
# first run), so `make test` stays fast.
set -euo pipefail
pkgs=(cmake g++ make ninja-build pkg-config
      libeigen3-dev libtbb-dev libboost-dev libboost-program-options-dev
      libhdf5-dev hdf5-tools libsundials-dev libgtest-dev libbenchmark-dev
      python3 python3-h5py python3-numpy python3-matplotlib python3-pandas
      libpagmo-dev python3-openturns pybind11-dev python3-dev python3-pytest clang-format
      chromium python3-nbclient python3-nbformat python3-ipykernel)
missing=()
for p in "${pkgs[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
[ ${#missing[@]} -eq 0 ] && exit 0
echo "deps: installing ${missing[*]}" >&2
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1; then SUDO="sudo"; else
    echo "deps: missing packages (${missing[*]}) and not root; install them with apt-get" >&2
    exit 1
  fi
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
