#!/usr/bin/env bash
# Installs the Debian 12 packages tumbler needs. Idempotent: packages already present
# are skipped, so the README commands and CI can call it every time.
set -euo pipefail

packages=(
  build-essential cmake pkg-config
  libnlopt-cxx-dev libhdf5-dev hdf5-tools libeigen3-dev nlohmann-json3-dev
  libgtest-dev libcli11-dev libomp-dev
  python3 python3-matplotlib python3-numpy python3-h5py
  libopenmpi-dev openmpi-bin
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#packages[@]} packages present"
  exit 0
fi

echo "setup: installing ${missing[*]}"
sudo_cmd=()
if [ "$(id -u)" -ne 0 ]; then sudo_cmd=(sudo); fi
export DEBIAN_FRONTEND=noninteractive
"${sudo_cmd[@]}" apt-get update -qq
"${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
