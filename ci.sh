#!/usr/bin/env bash
# The project's one check script: what CI runs, and what a contributor runs locally.
#   ./ci.sh            Python test peers (tools/venv.sh), fmt, clippy, tests (incl. doctests), embedded build of the core
# Environment:
#   CONTACTUS_SKIP_EMBEDDED=1   continue (loudly) when the thumbv7em target cannot be installed
set -euo pipefail
cd "$(dirname "$0")"

step() { printf '\n==> %s\n' "$*"; }

step "toolchain"
cargo --version
rustc --version

EMBEDDED_TARGET=thumbv7em-none-eabihf
if ! rustup target list --installed 2>/dev/null | grep -qx "$EMBEDDED_TARGET"; then
  step "installing Rust target $EMBEDDED_TARGET"
  if ! rustup target add "$EMBEDDED_TARGET"; then
    if [ "${CONTACTUS_SKIP_EMBEDDED:-0}" = 1 ]; then
      echo "!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!"
      echo "!!! WARNING: could not install $EMBEDDED_TARGET; the embedded build is SKIPPED  !!!"
      echo "!!! (CONTACTUS_SKIP_EMBEDDED=1). This run does NOT show the core builds no_std. !!!"
      echo "!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!"
    else
      echo "error: could not install Rust target $EMBEDDED_TARGET." >&2
      echo "       Set CONTACTUS_SKIP_EMBEDDED=1 to run the rest anyway (the embedded build is then skipped)." >&2
      exit 1
    fi
  fi
fi

step "Python test peers (./.venv: pyigtl, franka-sim)"
tools/venv.sh
# With the venv in place, the tests against pyigtl and franka-sim must run, not skip.
export CONTACTUS_REQUIRE_PYIGTL=1
export CONTACTUS_REQUIRE_FRANKA_SIM=1

step "cargo fmt --check"
cargo fmt --all -- --check

step "cargo clippy --workspace --all-targets -- -D warnings"
cargo clippy --workspace --all-targets -- -D warnings

step "cargo test --workspace"
cargo test --workspace

if rustup target list --installed 2>/dev/null | grep -qx "$EMBEDDED_TARGET"; then
  step "cargo build -p contactus-core --target $EMBEDDED_TARGET --release"
  cargo build -p contactus-core --target "$EMBEDDED_TARGET" --release
fi

step "all checks passed"
