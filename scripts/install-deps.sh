#!/usr/bin/env bash
# Installs what gelcollapse needs on a Debian machine, only where it is missing:
# Debian's SUNDIALS 6.4 (libsundials-dev), libclang for bindgen, a C toolchain, valgrind (the
# wrapper's leak check in `make test`), git (the commit recorded in summary.json), and the crates.
set -euo pipefail

packages=(libsundials-dev libclang-dev build-essential pkg-config valgrind git)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

if [ "${#missing[@]}" -gt 0 ]; then
  echo "installing Debian packages: ${missing[*]}"
  sudo=""
  if [ "$(id -u)" -ne 0 ]; then
    command -v sudo >/dev/null || { echo "error: need root or sudo to install ${missing[*]}" >&2; exit 1; }
    sudo="sudo"
  fi
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${missing[@]}"
fi

command -v cargo >/dev/null || {
  echo "error: cargo not found; install the Rust toolchain (https://rustup.rs) and rerun" >&2
  exit 1
}
cargo fetch --quiet
