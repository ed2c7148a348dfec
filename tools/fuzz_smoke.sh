#!/usr/bin/env bash
# Fuzz smoke run: every cargo-fuzz target in fuzz/ for ${FUZZ_SECONDS:-30} s, one process
# (one libFuzzer worker, no -jobs), seeded from fuzz/corpus/<target>/ (read only: new inputs go
# to a scratch corpus), failing on any crash, panic, sanitizer report, timeout or OOM.
#   tools/fuzz_smoke.sh                 all targets, 30 s each
#   FUZZ_SECONDS=300 tools/fuzz_smoke.sh igtl_decode controller
# Needs the nightly toolchain (cargo-fuzz builds with -Zsanitizer=address); without it this
# prints a loud SKIP and exits 0. Installs cargo-fuzz (cargo install cargo-fuzz --locked) when
# missing. A crash input is kept in fuzz/artifacts/<target>/ (reproduce:
# cargo +nightly fuzz run --fuzz-dir fuzz <target> fuzz/artifacts/<target>/crash-...).
# ci.sh runs it with FUZZ_SECONDS=10.
set -euo pipefail
cd "$(dirname "$0")/.."

seconds="${FUZZ_SECONDS:-30}"
export CARGO_BUILD_JOBS="${CARGO_BUILD_JOBS:-1}"

if ! cargo +nightly --version >/dev/null 2>&1; then
  echo "!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!"
  echo "!!! SKIP: no nightly Rust toolchain (rustup toolchain install nightly):  !!!"
  echo "!!! the fuzz targets were NOT run.                                       !!!"
  echo "!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!"
  exit 0
fi

if ! cargo +nightly fuzz --version >/dev/null 2>&1; then
  echo "==> installing cargo-fuzz"
  cargo install cargo-fuzz --locked
fi

if [ "$#" -gt 0 ]; then
  targets=("$@")
else
  mapfile -t targets < <(cargo +nightly fuzz list --fuzz-dir fuzz)
fi

echo "==> building ${#targets[@]} fuzz targets"
cargo +nightly fuzz build --fuzz-dir fuzz

scratch="$(mktemp -d)"
trap 'rm -rf "$scratch"' EXIT
failed=()
for t in "${targets[@]}"; do
  echo
  echo "==> fuzz $t for ${seconds} s"
  mkdir -p "$scratch/$t"
  corpora=("$scratch/$t")
  [ -d "fuzz/corpus/$t" ] && corpora+=("fuzz/corpus/$t")
  set +e
  cargo +nightly fuzz run --fuzz-dir fuzz "$t" "${corpora[@]}" -- \
    -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 2>&1 |
    tee "$scratch/$t.log"
  rc="${PIPESTATUS[0]}"
  set -e
  if [ "$rc" -eq 0 ]; then
    runs="$(grep -Eo 'stat::number_of_executed_units: *[0-9]+' "$scratch/$t.log" | grep -Eo '[0-9]+$' || true)"
    echo "==> $t: ok, ${runs:-?} executions in ${seconds} s"
  else
    echo "==> $t: FAILED (exit $rc; the input is in fuzz/artifacts/$t/)"
    failed+=("$t")
  fi
done

echo
if [ "${#failed[@]}" -gt 0 ]; then
  echo "FAILED: ${failed[*]}"
  exit 1
fi
echo "all ${#targets[@]} fuzz targets ran ${seconds} s each without a crash"
