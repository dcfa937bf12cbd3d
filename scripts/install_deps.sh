#!/usr/bin/env bash
# Installs the Debian 12 packages gmap's build, tests, tools and demo need. Idempotent: it only
# calls apt-get when something is missing. Run as root (or with sudo available).
set -euo pipefail
packages=(
  build-essential cmake ccache pkg-config git clang-format
  libeigen3-dev libfcl-dev libccd-dev liboctomap-dev libnanoflann-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  liburdfdom-dev libtinyobjloader-dev libembree-dev libcli11-dev nlohmann-json3-dev libstb-dev
  liborocos-kdl-dev libkdl-parser-dev
)
if [[ "${GMAP_WITH_TORCH:-ON}" == "ON" ]]; then packages+=(libtorch-dev); fi
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "gmap: installing ${missing[*]}"
  SUDO=""
  [[ $(id -u) -eq 0 ]] || SUDO=sudo
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
