#!/usr/bin/env bash
# Creates bench/peer/.venv with the pinned numpy and scipy used by the Python peer benchmarks,
# and matplotlib for the work-precision diagrams of bench/wpd.py.
# CI does not need this: the peers are run by hand (see check_agreement.py).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
python="${PYTHON:-python3}"
"$python" -m venv "$here/.venv"
"$here/.venv/bin/python" -m pip install --quiet --upgrade pip
"$here/.venv/bin/python" -m pip install --quiet numpy==2.1.3 scipy==1.14.1 matplotlib==3.11.2
"$here/.venv/bin/python" -c 'import numpy, scipy, matplotlib, sys; print("python", sys.version.split()[0], "numpy", numpy.__version__, "scipy", scipy.__version__, "matplotlib", matplotlib.__version__)'
