#!/usr/bin/env bash
# Memory check of the SUNDIALS wrapper: runs the IDA example (examples/ida_default.rs) under
# valgrind's leak checker and fails if valgrind finds a memory error or any definitely/indirectly
# lost block. A short case (N = 100 cells to t = 0.5 t_s) exercises every handle (context,
# vectors, band matrix, linear solver, IDA memory, root finding, IDACalcIC) and their Drops.
#
# With --cli it runs the whole program instead (`gelcollapse run`, which also draws the plots)
# with valgrind's default leak kinds (definite and possible) as errors: the plot font cache,
# a static that lives until exit, shows as "possibly lost" there (52,135 bytes in 29 blocks,
# measured at N = 100 to t = 0.5), so it is suppressed by scripts/valgrind-fonts.supp, which
# states why; pass the same file to your own `valgrind --error-exitcode` runs of gelcollapse.
#
# The build profile is $PROFILE (default release); `make test` passes PROFILE=test so that the
# check reuses the dependencies `cargo test` has just built instead of building them a second
# time (minutes of CI). Both profiles are optimised, so valgrind sees the same code paths.
#
# FEATURES (optional) are the crate features to build with: `make test` passes those of its
# `cargo test`, so that the library is not compiled a second time for other features.
#
# Usage: [PROFILE=release|test] [FEATURES=...] scripts/valgrind-check.sh [--cli] [cells] [t_end]
#        (about 30 s once the dependencies are built)
set -euo pipefail
cd "$(dirname "$0")/.."
cli=0
if [ "${1:-}" = "--cli" ]; then cli=1; shift; fi
cells="${1:-100}"
t_end="${2:-0.5}"
profile="${PROFILE:-release}"
features=()
if [ -n "${FEATURES:-}" ]; then features=(--features "$FEATURES"); fi
case "$profile" in
  release) dir=release ;;
  test | dev) dir=debug ;;  # both write to target/debug
  *) echo "valgrind-check: PROFILE must be release or test, not $profile" >&2; exit 2 ;;
esac
command -v valgrind >/dev/null || { echo "valgrind not found (apt-get install valgrind)" >&2; exit 2; }
log="$(mktemp)"
out="$(mktemp -d)"
trap 'rm -rf "$log" "$out"' EXIT
set +e
if [ "$cli" = 1 ]; then
  cargo build --profile "$profile" "${features[@]}" --bin gelcollapse || exit 1
  bin="${CARGO_TARGET_DIR:-target}/$dir/gelcollapse"
  valgrind --leak-check=full --num-callers=40 --error-exitcode=99 \
    --suppressions=scripts/valgrind-fonts.supp \
    "$bin" run --cells "$cells" --t-end "$t_end" --no-progress --out "$out/run" >/dev/null 2>"$log"
else
  cargo build --profile "$profile" "${features[@]}" --example ida_default || exit 1
  bin="${CARGO_TARGET_DIR:-target}/$dir/examples/ida_default"
  valgrind --leak-check=full --show-leak-kinds=definite,indirect \
    --errors-for-leak-kinds=definite,indirect --error-exitcode=99 \
    "$bin" "$cells" "$t_end" 2>"$log"
fi
status=$?
set -e
grep -E "ERROR SUMMARY|definitely lost|indirectly lost|possibly lost|suppressed:|All heap blocks" "$log" || true
if [ "$status" -ne 0 ]; then
  echo "valgrind-check: FAILED (exit $status); full log:" >&2
  cat "$log" >&2
  exit 1
fi
echo "valgrind-check: OK (0 bytes definitely lost, no memory errors)"
