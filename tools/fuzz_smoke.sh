#!/usr/bin/env bash
# Fuzz check: every cargo-fuzz target in fuzz/, in two stages, one process each (one libFuzzer
# worker, no -jobs), failing on any crash, panic, sanitizer report, timeout or OOM:
#   1. corpus replay: each target runs every committed input of fuzz/corpus/<target>/ once
#      (saved crash inputs included), so a model gone stale against the code fails here, at
#      once, whatever the fuzzing finds in its short run;
#   2. fuzzing: each target for ${FUZZ_SECONDS:-30} s, seeded from fuzz/corpus/<target>/ (read
#      only: new inputs go to a scratch corpus).
#   tools/fuzz_smoke.sh                 all targets, 30 s each
#   FUZZ_SECONDS=300 tools/fuzz_smoke.sh igtl_decode controller
#   FUZZ_SECONDS=0 tools/fuzz_smoke.sh  the corpus replay only
# Needs the nightly toolchain (cargo-fuzz builds with -Zsanitizer=address) and cargo-fuzz: the
# script installs them when missing (rustup toolchain install nightly --profile minimal;
# cargo install cargo-fuzz --locked) and FAILS when it cannot: a check that cannot run is a
# failed check, never a skip. A target without a committed corpus fails too. A crash input is
# kept in fuzz/artifacts/<target>/ (reproduce:
# cargo +nightly fuzz run --fuzz-dir fuzz <target> fuzz/artifacts/<target>/crash-...).
# FUZZ_OPT_LEVEL=N builds the targets at opt-level N instead of fuzz/Cargo.toml's release
# level (3): ci.sh's smoke run uses 1, which builds in less time and fuzzes slower, a trade for
# a 10 s run (a long run keeps 3).
# Every stage prints its elapsed time. ci.sh runs it with FUZZ_SECONDS=10 FUZZ_OPT_LEVEL=1.
set -euo pipefail
cd "$(dirname "$0")/.."

seconds="${FUZZ_SECONDS:-30}"
export CARGO_BUILD_JOBS="${CARGO_BUILD_JOBS:-1}"
t_all=$SECONDS

fail() {
  echo "error: $1" >&2
  echo "error: the fuzz targets cannot run here: FAILED" >&2
  exit 1
}

if ! cargo +nightly --version >/dev/null 2>&1; then
  echo "==> installing the nightly toolchain (rustup toolchain install nightly --profile minimal)"
  rustup toolchain install nightly --profile minimal ||
    fail "no nightly Rust toolchain, and rustup could not install it"
  cargo +nightly --version >/dev/null 2>&1 || fail "the nightly toolchain does not run after installing it"
fi

if ! cargo +nightly fuzz --version >/dev/null 2>&1; then
  echo "==> installing cargo-fuzz (cargo install cargo-fuzz --locked)"
  t=$SECONDS
  cargo install cargo-fuzz --locked || fail "cargo-fuzz is missing and could not be installed"
  cargo +nightly fuzz --version >/dev/null 2>&1 || fail "cargo-fuzz does not run after installing it"
  echo "==> cargo-fuzz installed in $((SECONDS - t)) s"
fi
cargo +nightly --version
cargo +nightly fuzz --version

if [ "$#" -gt 0 ]; then
  targets=("$@")
else
  mapfile -t targets < <(cargo +nightly fuzz list --fuzz-dir fuzz)
fi
[ "${#targets[@]}" -gt 0 ] || fail "cargo fuzz list found no targets"

if [ -n "${FUZZ_OPT_LEVEL:-}" ]; then
  export CARGO_PROFILE_RELEASE_OPT_LEVEL="$FUZZ_OPT_LEVEL"
fi
echo "==> building ${#targets[@]} fuzz targets (opt-level ${CARGO_PROFILE_RELEASE_OPT_LEVEL:-3})"
t=$SECONDS
cargo +nightly fuzz build --fuzz-dir fuzz
echo "==> build: $((SECONDS - t)) s"

scratch="$(mktemp -d)"
trap 'rm -rf "$scratch"' EXIT
failed=()

# Stage 1: every committed input, once. Files (not a directory) make libFuzzer run each one and
# stop; the exit status is the first failure.
echo
echo "==> stage 1: corpus replay (fuzz/corpus/<target>/, every input once)"
t_stage=$SECONDS
for t in "${targets[@]}"; do
  mapfile -t seeds < <(find "fuzz/corpus/$t" -type f 2>/dev/null | sort)
  if [ "${#seeds[@]}" -eq 0 ]; then
    echo "==> $t: FAILED (no committed seed corpus in fuzz/corpus/$t/)"
    failed+=("$t (no corpus)")
    continue
  fi
  t0=$SECONDS
  set +e
  cargo +nightly fuzz run --fuzz-dir fuzz "$t" "${seeds[@]}" -- -timeout=10 -rss_limit_mb=2048 \
    >"$scratch/$t.replay.log" 2>&1
  rc=$?
  set -e
  if [ "$rc" -eq 0 ]; then
    echo "==> $t: ${#seeds[@]} inputs replayed, ok ($((SECONDS - t0)) s)"
  else
    tail -40 "$scratch/$t.replay.log"
    echo "==> $t: FAILED on its committed corpus (exit $rc, $((SECONDS - t0)) s): the target's model and the code disagree"
    failed+=("$t (corpus)")
  fi
done
echo "==> stage 1: $((SECONDS - t_stage)) s"

# Stage 2: fuzzing.
if [ "$seconds" -gt 0 ]; then
  echo
  echo "==> stage 2: fuzzing, ${seconds} s per target"
  t_stage=$SECONDS
  for t in "${targets[@]}"; do
    echo
    echo "==> fuzz $t for ${seconds} s"
    mkdir -p "$scratch/$t"
    corpora=("$scratch/$t")
    [ -d "fuzz/corpus/$t" ] && corpora+=("fuzz/corpus/$t")
    t0=$SECONDS
    set +e
    cargo +nightly fuzz run --fuzz-dir fuzz "$t" "${corpora[@]}" -- \
      -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 2>&1 |
      tee "$scratch/$t.log"
    rc="${PIPESTATUS[0]}"
    set -e
    if [ "$rc" -eq 0 ]; then
      runs="$(grep -Eo 'stat::number_of_executed_units: *[0-9]+' "$scratch/$t.log" | grep -Eo '[0-9]+$' || true)"
      echo "==> $t: ok, ${runs:-?} executions in $((SECONDS - t0)) s"
    else
      echo "==> $t: FAILED (exit $rc after $((SECONDS - t0)) s; the input is in fuzz/artifacts/$t/)"
      failed+=("$t")
    fi
  done
  echo "==> stage 2: $((SECONDS - t_stage)) s"
fi

echo
if [ "${#failed[@]}" -gt 0 ]; then
  echo "FAILED: ${failed[*]} (total $((SECONDS - t_all)) s)"
  exit 1
fi
echo "all ${#targets[@]} fuzz targets: committed corpus replayed, ${seconds} s of fuzzing each, no crash (total $((SECONDS - t_all)) s)"
