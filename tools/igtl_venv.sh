#!/usr/bin/env bash
# Creates ./.venv with the pinned pyigtl the OpenIGTLink tests compare against (idempotent).
#   tools/igtl_venv.sh        then: cargo test -p contactus-igtl
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
if ! .venv/bin/python -c 'import importlib.metadata as m, sys; sys.exit(m.version("pyigtl") != "0.3.4")' 2>/dev/null; then
  .venv/bin/pip install --quiet pyigtl==0.3.4 numpy
fi
.venv/bin/python -c 'import importlib.metadata as m; print("pyigtl", m.version("pyigtl"), "numpy", m.version("numpy"))'
