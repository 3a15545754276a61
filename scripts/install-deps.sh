#!/usr/bin/env bash
# Installs what gelcollapse needs on a Debian machine, only where it is missing:
# Debian's SUNDIALS 6.4 (libsundials-dev, with IDAS and CVODES), libclang for bindgen, a C toolchain, valgrind (the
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

# gelcollapse links SUNDIALS' sensitivity-capable integrators, IDAS and CVODES (never IDA or
# CVODE beside them: the SUNDIALS guides forbid linking both); libsundials-dev ships both and
# their headers (Debian 12: libsundials_idas.so.5, libsundials_cvodes.so.6).
for lib in idas cvodes; do
  [ -e "/usr/include/$lib/$lib.h" ] || {
    echo "error: /usr/include/$lib/$lib.h missing; libsundials-dev should ship SUNDIALS' $lib" >&2
    exit 1
  }
  ldconfig -p 2>/dev/null | grep -q "libsundials_$lib\.so" ||
    ls /usr/lib/*/"libsundials_$lib.so" >/dev/null 2>&1 || {
    echo "error: libsundials_$lib.so not found; libsundials-dev should ship it" >&2
    exit 1
  }
done

command -v cargo >/dev/null || {
  echo "error: cargo not found; install the Rust toolchain (https://rustup.rs) and rerun" >&2
  exit 1
}
cargo fetch --quiet
