#!/usr/bin/env bash
# Memory check of the SUNDIALS wrapper: runs the IDA example (examples/ida_default.rs) under
# valgrind's leak checker and fails if valgrind finds a memory error or any definitely/indirectly
# lost block. A short case (N = 100 cells to t = 0.5 t_s) exercises every handle (context,
# vectors, band matrix, linear solver, IDA memory, root finding, IDACalcIC) and their Drops.
#
# Usage: scripts/valgrind-check.sh [cells] [t_end]      (takes about 30 s incl. the build)
set -euo pipefail
cd "$(dirname "$0")/.."
cells="${1:-100}"
t_end="${2:-0.5}"
command -v valgrind >/dev/null || { echo "valgrind not found (apt-get install valgrind)" >&2; exit 2; }
cargo build --release --example ida_default
bin="${CARGO_TARGET_DIR:-target}/release/examples/ida_default"
log="$(mktemp)"
trap 'rm -f "$log"' EXIT
set +e
valgrind --leak-check=full --show-leak-kinds=definite,indirect \
  --errors-for-leak-kinds=definite,indirect --error-exitcode=99 \
  "$bin" "$cells" "$t_end" 2>"$log"
status=$?
set -e
grep -E "ERROR SUMMARY|definitely lost|indirectly lost|All heap blocks" "$log" || true
if [ "$status" -ne 0 ]; then
  echo "valgrind-check: FAILED (exit $status); full log:" >&2
  cat "$log" >&2
  exit 1
fi
echo "valgrind-check: OK (0 bytes definitely lost, no memory errors)"
