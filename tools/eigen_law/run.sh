#!/usr/bin/env bash
# The impedance law, Rust (contactus_core::law::impedance) against the C++17/Eigen reference
# (tools/eigen_law/law.cpp), timed back to back in one run (docs/performance.md, "The law
# against Eigen"):
#   1. builds `contactus` (release) and writes 4096 law cases with it (bench --law-cases);
#   2. compiles law.cpp with g++ -O3 -march=x86-64 -DNDEBUG (the Rust build's target level)
#      and, as a variant, -march=native (FMA, AVX);
#   3. each C++ binary first checks its outputs against the Rust law's on every case (1e-9
#      absolute, every field, both gains) and fails the script if they differ;
#   4. ROUNDS times: `contactus bench --json` (its `law`, `law_c1_c8` keys), then both C++
#      binaries, each over CALLS evaluations; prints every round and a table of the medians
#      over the rounds with the ratio Rust / Eigen.
# Environment:
#   ROUNDS=3        rounds of (Rust, Eigen x86-64, Eigen native)
#   CALLS=1000000   law evaluations per item and round (the harness' --steps)
#   CXX=g++         the C++ compiler
# Installs libeigen3-dev with apt-get when the headers are missing (as root, or with sudo).
# Builds into ${CARGO_TARGET_DIR:-target}; the C++ binaries and the cases go to a temporary
# directory. Prints the load average before and after: compare runs on a quiet machine.
set -euo pipefail
cd "$(dirname "$0")/../.."

ROUNDS="${ROUNDS:-3}"
CALLS="${CALLS:-1000000}"
CXX="${CXX:-g++}"
TARGET_DIR="${CARGO_TARGET_DIR:-target}"
export CARGO_BUILD_JOBS="${CARGO_BUILD_JOBS:-1}"

EIGEN_INC=/usr/include/eigen3
if [ ! -f "$EIGEN_INC/Eigen/Cholesky" ]; then
  echo "==> installing libeigen3-dev (apt-get)"
  sudo=()
  if [ "$(id -u)" != 0 ]; then
    command -v sudo >/dev/null 2>&1 || { echo "error: not root and no sudo: install libeigen3-dev" >&2; exit 1; }
    sudo=(sudo -n)
  fi
  "${sudo[@]}" apt-get install -y --no-install-recommends libeigen3-dev ||
    { "${sudo[@]}" apt-get update && "${sudo[@]}" apt-get install -y --no-install-recommends libeigen3-dev; }
fi
eigen_version=$(grep -E '#define EIGEN_(WORLD|MAJOR|MINOR)_VERSION' "$EIGEN_INC/Eigen/src/Core/util/Macros.h" |
  awk '{printf "%s%s", sep, $3; sep="."}')

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

echo "==> cargo build --release -p contactus"
cargo build --release -p contactus
contactus="$TARGET_DIR/release/contactus"
"$contactus" bench --law-cases "$work/cases.bin" --steps 4096

flags=(-std=c++17 -O3 -DNDEBUG -I"$EIGEN_INC")
echo "==> $CXX ${flags[*]} -march=x86-64 / -march=native  (Eigen $eigen_version, $($CXX --version | head -1))"
"$CXX" "${flags[@]}" -march=x86-64 tools/eigen_law/law.cpp -o "$work/eigen_x86-64"
"$CXX" "${flags[@]}" -march=native tools/eigen_law/law.cpp -o "$work/eigen_native"

echo "==> same scope: the C++ outputs against the Rust law's on 4096 cases"
for v in x86-64 native; do
  "$work/eigen_$v" "$work/cases.bin" 1 | python3 -c 'import json,sys; c=json.load(sys.stdin)["check"]; print("  '"$v"':", c)' ||
    { echo "error: the Eigen reference ($v) disagrees with the Rust law" >&2; exit 1; }
done

echo "==> $ROUNDS rounds of $CALLS calls per item; commit $(git rev-parse --short HEAD)$(git diff --quiet HEAD -- core lab || echo ' + local changes'); $(uptime)"
for r in $(seq "$ROUNDS"); do
  "$contactus" bench --json --frames 10 --cold-mib 1 --steps "$CALLS" >"$work/rust.$r.json"
  "$work/eigen_x86-64" "$work/cases.bin" "$CALLS" >"$work/x86-64.$r.json"
  "$work/eigen_native" "$work/cases.bin" "$CALLS" >"$work/native.$r.json"
done
echo "==> done; $(uptime)"

python3 - "$work" "$ROUNDS" <<'EOF'
import json, statistics, sys
work, rounds = sys.argv[1], int(sys.argv[2])
cols = [("rust", "Rust (x86-64)"), ("x86-64", "Eigen -march=x86-64"), ("native", "Eigen -march=native")]
med = {}
for item in ("law", "law_c1_c8"):
    for key, _ in cols:
        vals = [json.load(open(f"{work}/{key}.{r}.json"))[item]["median_ns"] for r in range(1, rounds + 1)]
        med[(item, key)] = (statistics.median(vals), vals)
print(f"median per call, ns (median of {rounds} rounds; each round's median in brackets; clock overhead included)")
print(f"{'item':<12}" + "".join(f"{name:>28}" for _, name in cols) + f"{'Rust/Eigen x86-64':>20}{'Rust/Eigen native':>20}")
for item in ("law", "law_c1_c8"):
    row = f"{item:<12}"
    for key, _ in cols:
        m, vals = med[(item, key)]
        row += f"{m:>10.0f} {str(vals):>17}"
    rust = med[(item, 'rust')][0]
    row += f"{rust / med[(item, 'x86-64')][0]:>20.2f}{rust / med[(item, 'native')][0]:>20.2f}"
    print(row)
EOF
