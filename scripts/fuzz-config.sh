#!/usr/bin/env bash
# Fuzzes the TOML config parser for a bounded time (not run by CI): scripts/fuzz-config.sh [SECONDS]
# Needs cargo-fuzz (`cargo install cargo-fuzz`); on a stable toolchain RUSTC_BOOTSTRAP=1 lets it
# pass its -Z sanitizer flags. Crashes land in fuzz/artifacts/config_parser/.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-120}"
mkdir -p fuzz/corpus/config_parser
printf 'phi0 = 0.25\nu = 30.0\ncells = 1000\nt_end = 4.0\nsolver = "ida"\ntimes = "0:4:41"\n' \
  > fuzz/corpus/config_parser/default.toml
printf 'phi0 = 0.3\ntimes = [0.0, 0.5, 1.0]\ncfl = 0.9\ndt = 0.01\nout = "x"\n' \
  > fuzz/corpus/config_parser/list.toml
RUSTC_BOOTSTRAP=1 cargo fuzz run config_parser fuzz/corpus/config_parser -- \
  -max_total_time="$seconds" -max_len=512 2>&1 | tail -n 15
