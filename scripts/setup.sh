#!/usr/bin/env bash
# Installs every Debian package ATRS needs (build, tests, benchmarks, scripts).
# Idempotent and non-interactive: packages already installed are skipped.
set -euo pipefail

PACKAGES=(
  build-essential cmake pkg-config git
  libeigen3-dev libtbb-dev nlohmann-json3-dev libspdlog-dev libfmt-dev
  catch2 libbenchmark-dev libcli11-dev
  coinor-libipopt-dev
  libtorch-dev libopenblas-dev
  libnoise-dev
  python3 python3-dev python3-numpy python3-matplotlib python3-torch python3-cvxopt pybind11-dev
  python3-venv python3-pip python3-build mypy
  clang libclang-rt-14-dev
  openmpi-bin libopenmpi-dev libgloo-dev
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#PACKAGES[@]} packages already installed"
  exit 0
fi

echo "setup: installing ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
