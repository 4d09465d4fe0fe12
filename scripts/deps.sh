#!/usr/bin/env bash
# Installs the Debian packages pcl_subsym needs, only those that are missing
# (apt-get update runs once, and only when something has to be installed).
set -euo pipefail
packages=(cmake make g++ pkg-config libpcl-dev libeigen3-dev libflann-dev libboost-dev
          nlohmann-json3-dev libgtest-dev libcli11-dev python3 python3-distributed clang libclang-rt-14-dev)
missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "deps: all ${#packages[@]} packages present"
  exit 0
fi
echo "deps: installing ${missing[*]}"
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
echo "deps: done"
