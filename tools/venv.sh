#!/usr/bin/env bash
# Creates ./.venv with the pinned Python test peers (idempotent):
#   pyigtl 0.3.4   an independent OpenIGTLink implementation (igtl tests, e2e probe stream)
#   franka-sim 1.1.7  a MuJoCo FCI v10 server (the e2e robot; entry point run-franka-sim-server)
#   mcap 1.6.0, mcap-protobuf-support 0.6.0  a second reader of the run logs (log_viewers test)
#   tools/venv.sh        then: cargo test --workspace
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
have() {
  .venv/bin/python -c "import importlib.metadata as m, sys; sys.exit(m.version('$1') != '$2')" 2>/dev/null
}
if ! have pyigtl 0.3.4 || ! have franka-sim 1.1.7 || ! have mcap 1.6.0 || ! have mcap-protobuf-support 0.6.0; then
  .venv/bin/pip install --quiet pyigtl==0.3.4 numpy franka-sim==1.1.7 mcap==1.6.0 mcap-protobuf-support==0.6.0
fi
.venv/bin/python -c 'import importlib.metadata as m; print(*(f"{p} {m.version(p)}" for p in ("pyigtl", "numpy", "franka-sim", "mujoco", "mcap", "mcap-protobuf-support")))'
test -x .venv/bin/run-franka-sim-server
