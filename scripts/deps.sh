#!/usr/bin/env bash
# Installs the Debian packages slipbench needs, only those that are missing.
# Idempotent and quiet when everything is present (the usual case after the
# first run), so `make test` stays fast.
#
#   scripts/deps.sh          the build and `make test`
#   scripts/deps.sh slurm    also slurm-wlm and munge, for `make test-slurm`
#                            (their packaged services are not started)
set -euo pipefail
pkgs=(cmake g++ make ninja-build pkg-config
      libeigen3-dev libtbb-dev libboost-dev libboost-program-options-dev
      libhdf5-dev hdf5-tools libsundials-dev libgtest-dev libbenchmark-dev
      python3 python3-h5py python3-numpy python3-matplotlib python3-pandas
      libpagmo-dev python3-openturns pybind11-dev python3-dev python3-pytest clang-format
      chromium python3-nbclient python3-nbformat python3-ipykernel)
for set in "$@"; do
  case "$set" in
    slurm) pkgs+=(slurm-wlm munge) ;;
    *) echo "deps: unknown package set '$set' (known: slurm)" >&2; exit 2 ;;
  esac
done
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
# A package's init script must not start a system daemon here (munge's and
# slurm's would): where no policy-rc.d forbids it, one is put in place for the
# install and removed after.
policy=/usr/sbin/policy-rc.d
if [ ! -e "$policy" ]; then
  printf '#!/bin/sh\nexit 101\n' | $SUDO tee "$policy" >/dev/null
  $SUDO chmod 755 "$policy"
  trap '$SUDO rm -f "$policy"' EXIT
fi
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
