#!/usr/bin/env bash
# Kept for ci.sh and existing instructions: the venv now holds every Python test peer
# (pyigtl for the OpenIGTLink tests, franka-sim for the end-to-end tests); see tools/venv.sh.
#   tools/igtl_venv.sh        then: cargo test -p contactus-igtl
set -euo pipefail
exec "$(dirname "$0")/venv.sh" "$@"
