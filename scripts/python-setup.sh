#!/usr/bin/env bash
# Builds and installs the Python package (python/) into python/.venv: a virtual
# environment with pinned numpy, pytest and maturin, then `pip install ./python`, which compiles
# the extension in release mode (cargo reuses the workspace's target/). Idempotent: a second run
# only rebuilds what changed. Needs what scripts/install-deps.sh installs, and python3 >= 3.9.
# PROFILE=dev builds the extension with Cargo's dev profile instead: `make test` does, because
# the dev profile's library and dependencies are the very ones `cargo test` has just built
# (Cargo.toml: the library at opt-level 3, line tables only), so nothing is compiled again in
# release mode but the bindings themselves. (Not PROFILE=test: Cargo builds a test harness
# under that profile, not a loadable module.) `make python` installs a release build.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$root/python/.venv"
python="${PYTHON:-python3}"
if [ ! -x "$venv/bin/python" ]; then
  "$python" -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check \
  "numpy>=1.22,<3" "pytest>=7,<9" "maturin>=1.5,<2"
# --no-build-isolation: build with the venv's maturin (on PATH) instead of fetching one per install.
export PATH="$venv/bin:$PATH"
if [ -n "${PROFILE:-}" ] && [ "$PROFILE" != release ]; then
  export MATURIN_PEP517_ARGS="--profile $PROFILE"
fi
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check --no-build-isolation \
  --force-reinstall --no-deps "$root/python"
"$venv/bin/python" -c 'import gelcollapse, numpy, sys; print("gelcollapse", gelcollapse.__version__, "python", sys.version.split()[0], "numpy", numpy.__version__)'
