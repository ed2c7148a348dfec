#!/usr/bin/env bash
# One torque path by visibility: outside contactus-core, without its `internals` feature, the
# controller's step, step_draining and the law do not compile; the loop body does. Each file
# here is compiled (metadata only, seconds) against the core that
#   cargo build -p contactus-core --target thumbv7em-none-eabihf --release
# has just built: that build is of the core alone, so `internals` is off (in a workspace build
# the lab turns it on for every crate, which is why this is not a test of the workspace).
#   private_*.rs   must fail, with the error code named in the table below
#   public_*.rs    must compile (the control: the harness compiles what it should)
# The same check as the compile_fail doctest on `Controller` (`cargo test -p contactus-core
# --doc`), without building the core's dev-dependencies.
set -euo pipefail
cd "$(dirname "$0")/../.."

target="${EMBEDDED_TARGET:-thumbv7em-none-eabihf}"
dir="${CARGO_TARGET_DIR:-target}/$target/release"
rlib="$dir/libcontactus_core.rlib"
# The core's proc macros (serde's derive) are built for the host, beside the host's release build.
host_deps="${CARGO_TARGET_DIR:-target}/release/deps"
[ -f "$rlib" ] || { echo "error: $rlib is missing: run cargo build -p contactus-core --target $target --release first" >&2; exit 1; }
edition=$(sed -n 's/^edition = "\(.*\)"/\1/p' Cargo.toml | head -1)
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT

compile() {
  rustc --edition "$edition" --target "$target" --crate-type lib --emit metadata \
    --crate-name "$(basename "$1" .rs)" -L "dependency=$dir/deps" -L "dependency=$host_deps" \
    --extern "contactus_core=$rlib" --out-dir "$out" "$1" 2>"$out/stderr"
}

declare -A expect=(
  [private_step.rs]=E0624
  [private_step_draining.rs]=E0624
  [private_law.rs]=E0603
)
failed=0
for f in tools/visibility/public_*.rs; do
  if compile "$f"; then
    echo "ok: $f compiles"
  else
    cat "$out/stderr" >&2
    echo "error: $f does not compile against the core without internals" >&2
    failed=1
  fi
done
for f in tools/visibility/private_*.rs; do
  code="${expect[$(basename "$f")]:-}"
  [ -n "$code" ] || { echo "error: $f has no expected error code in check.sh" >&2; failed=1; continue; }
  if compile "$f"; then
    echo "error: $f compiles: the controller's internals are public without the feature" >&2
    failed=1
  elif grep -q "error\[$code\]" "$out/stderr"; then
    echo "ok: $f refused with $code"
  else
    cat "$out/stderr" >&2
    echo "error: $f failed to compile, but not with $code (above)" >&2
    failed=1
  fi
done
exit "$failed"
