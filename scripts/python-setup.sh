#!/usr/bin/env bash
# Builds and installs the Python package (python/, issue 17) into python/.venv: a virtual
# environment with pinned numpy, pytest and maturin, then `pip install ./python`, which compiles
# the extension in release mode (cargo reuses the workspace's target/). Idempotent: a second run
# only rebuilds what changed. Needs what scripts/install-deps.sh installs, and python3 >= 3.9.
# PROFILE=test builds the extension with the test profile instead (`make test` does, so that it
# links the library and dependencies `cargo test` has just built rather than compiling them all
# again in release mode); what `make python` installs for use is always a release build.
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
