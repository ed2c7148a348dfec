#!/usr/bin/env bash
# Side-by-side performance harness: each of our real-time paths against a reference of the
# same scope, measured in one run on this machine, reported as ratios (docs/performance.md,
# "Side by side"). Absolute times are not comparable between machines or even within a run
# (the clock of this VM moves); instruction counts and interleaved ratios are.
#
#   tools/perf/run.sh            # check, count, time; rewrites the table in docs/performance.md
#
# What it does:
#   1. builds `perf_frame` (lab/examples/perf_frame.rs) at the default x86-64 level and, with
#      NATIVE=1, with -C target-cpu=native (into $CARGO_TARGET_DIR/perf-native);
#   2. writes FRAMES frame cases with it (u8 512x128, the benches' frames, the core's outputs);
#   3. compiles tools/perf/frame.c (gcc -O3, -march=x86-64 and -march=native); each binary
#      checks its outputs against the core's, bit for bit, and the script fails otherwise;
#   4. counts instructions per frame under callgrind (only the frame function: ours
#      `process_one`, the C `frame_process`) for each build, and fails when ours exceeds
#      SLACK x the C's at the same level;
#   5. times them interleaved, ROUNDS times (ours, C, ours, C ...; each process TIME_ROUNDS
#      passes over the frames, each call timed alone), and reports the median of the
#      per-round ratios;
#   6. with LAW=1, runs tools/eigen_law/run.sh (ROUNDS=LAW_ROUNDS, CALLS=LAW_CALLS), which
#      checks the C++/Eigen law against ours and times them back to back;
#   7. writes the table, headed by the commit and the CPU model, between the markers
#      `<!-- perf:begin -->` and `<!-- perf:end -->` of docs/performance.md (DOC=0: print only).
# Environment: FRAMES=64 ROUNDS=5 TIME_ROUNDS=100 NATIVE=1 LAW=1 LAW_ROUNDS=1 LAW_CALLS=200000
#   SLACK=1.10 DOC=1 CC=gcc; PROFILE=release (PROFILE=dev: our side from the test profile,
#   as `cargo test` builds it, core at opt-level 2 with overflow checks); TIME=1 (TIME=0:
#   check and count only, no timing, law or table: the CI stage). Installs valgrind with apt-get when missing (as root or with sudo)
#   and fails when it cannot.
set -euo pipefail
cd "$(dirname "$0")/../.."

FRAMES="${FRAMES:-64}"
ROUNDS="${ROUNDS:-5}"
TIME_ROUNDS="${TIME_ROUNDS:-100}"
NATIVE="${NATIVE:-1}"
LAW="${LAW:-1}"
LAW_ROUNDS="${LAW_ROUNDS:-1}"
LAW_CALLS="${LAW_CALLS:-200000}"
SLACK="${SLACK:-1.10}"
DOC="${DOC:-1}"
PROFILE="${PROFILE:-release}"
TIME="${TIME:-1}"
if [ "$TIME" != 1 ]; then LAW=0 DOC=0; fi
CC="${CC:-gcc}"
TARGET_DIR="${CARGO_TARGET_DIR:-target}"
export CARGO_BUILD_JOBS="${CARGO_BUILD_JOBS:-1}"

if ! command -v valgrind >/dev/null 2>&1; then
  echo "==> installing valgrind (apt-get)"
  sudo=()
  if [ "$(id -u)" != 0 ]; then
    command -v sudo >/dev/null 2>&1 || { echo "error: not root and no sudo: install valgrind" >&2; exit 1; }
    sudo=(sudo -n)
  fi
  "${sudo[@]}" apt-get install -y --no-install-recommends valgrind ||
    { "${sudo[@]}" apt-get update && "${sudo[@]}" apt-get install -y --no-install-recommends valgrind; } ||
    { echo "error: valgrind could not be installed" >&2; exit 1; }
fi
command -v "$CC" >/dev/null 2>&1 || { echo "error: no C compiler ($CC)" >&2; exit 1; }

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

echo "==> cargo build --profile $PROFILE -p contactus-lab --example perf_frame"
cargo build --profile "$PROFILE" -p contactus-lab --example perf_frame
profile_dir=$([ "$PROFILE" = dev ] && echo debug || echo "$PROFILE")
levels=(x86-64)
declare -A ours=([x86-64]="$TARGET_DIR/$profile_dir/examples/perf_frame")
if [ "$NATIVE" = 1 ]; then
  echo "==> the same with -C target-cpu=native ($TARGET_DIR/perf-native)"
  RUSTFLAGS="-C target-cpu=native" CARGO_TARGET_DIR="$TARGET_DIR/perf-native" \
    cargo build --profile "$PROFILE" -p contactus-lab --example perf_frame
  levels+=(native)
  ours[native]="$TARGET_DIR/perf-native/$profile_dir/examples/perf_frame"
fi

cases="$work/frames.bin"
"${ours[x86-64]}" write "$cases" "$FRAMES"

for l in "${levels[@]}"; do
  "$CC" -std=c11 -O3 -march="$l" -Wall -Wextra -Werror -o "$work/frame_$l" tools/perf/frame.c -lm
  echo "==> the C frame path (-march=$l) against the core's outputs on $FRAMES frames"
  "$work/frame_$l" "$cases" check || { echo "error: the C frame path (-march=$l) differs from the core" >&2; exit 1; }
  if [ "$l" = native ]; then
    "${ours[native]}" write "$work/frames_native.bin" "$FRAMES"
    cmp -s "$cases" "$work/frames_native.bin" ||
      { echo "error: the native build of the core gives different frame outputs" >&2; exit 1; }
  fi
done

# Instructions per frame of one function under callgrind.
count() { # toggle-pattern command...
  local pattern=$1
  shift
  valgrind --tool=callgrind --callgrind-out-file="$work/cg.out" --toggle-collect="$pattern" \
    "$@" 2>&1 >/dev/null | sed -n 's/.*Collected : \([0-9]*\).*/\1/p'
}
declare -A ir
for l in "${levels[@]}"; do
  ir[ours_$l]=$(count '*process_one*' "${ours[$l]}" run "$cases" 1)
  ir[c_$l]=$(count frame_process "$work/frame_$l" "$cases" run 1)
  echo "==> instructions per frame, $l: ours $(( ${ir[ours_$l]} / FRAMES )), C $(( ${ir[c_$l]} / FRAMES ))"
  echo "ours_$l ${ir[ours_$l]}" >>"$work/ir.txt"
  echo "c_$l ${ir[c_$l]}" >>"$work/ir.txt"
done

if [ "$TIME" != 1 ]; then
  for l in "${levels[@]}"; do
    python3 -c 'import sys; o, c, s = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3]); print(f"==> {sys.argv[4]}: ours / C = {o / c:.3f} instructions (slack {s})"); sys.exit(o > s * c)' \
      "${ir[ours_$l]}" "${ir[c_$l]}" "$SLACK" "$l" ||
      { echo "error: ours is above $SLACK x the C reference's instructions ($l)" >&2; exit 1; }
  done
  exit 0
fi

echo "==> $ROUNDS interleaved rounds; $(uptime)"
for r in $(seq "$ROUNDS"); do
  for l in "${levels[@]}"; do
    "${ours[$l]}" run "$cases" "$TIME_ROUNDS" >"$work/t.ours_$l.$r"
    "$work/frame_$l" "$cases" run "$TIME_ROUNDS" >"$work/t.c_$l.$r"
  done
done
echo "==> done; $(uptime)"

law_out=""
if [ "$LAW" = 1 ]; then
  law_out=$(ROUNDS="$LAW_ROUNDS" CALLS="$LAW_CALLS" tools/eigen_law/run.sh 2>&1 | tail -3) ||
    { echo "$law_out" >&2; echo "error: tools/eigen_law/run.sh failed" >&2; exit 1; }
fi

commit="$(git rev-parse --short HEAD)$(git diff --quiet HEAD -- core lab tools/perf || echo ' + local changes')"
cpu=$(sed -n 's/^model name[[:space:]]*: //p' /proc/cpuinfo | head -1)
python3 - "$work" "$FRAMES" "$ROUNDS" "$SLACK" "$DOC" "$commit" "$cpu" "$(date -u '+%Y-%m-%d %H:%M UTC')" \
  "$law_out" "${levels[@]}" <<'EOF'
import json, re, statistics, sys
work, frames, rounds, slack, doc, commit, cpu, when, law_out = sys.argv[1:10]
levels = sys.argv[10:]
frames, rounds, slack = int(frames), int(rounds), float(slack)
ir = {}
for line in open(f"{work}/ir.txt"):
    k, v = line.split()
    ir[k] = int(v) / frames
rows, failed = [], []
for l in levels:
    ours = [json.load(open(f"{work}/t.ours_{l}.{r}"))["median_ns"] for r in range(1, rounds + 1)]
    ref = [json.load(open(f"{work}/t.c_{l}.{r}"))["median_ns"] for r in range(1, rounds + 1)]
    ratios = [o / c for o, c in zip(ours, ref)]
    ratio_ir = ir[f"ours_{l}"] / ir[f"c_{l}"]
    if ratio_ir > slack:
        failed.append(l)
    level = "x86-64 (SSE2, the default build)" if l == "x86-64" else "native (`-C target-cpu=native` / `-march=native`)"
    rows.append(
        f"| frame u8 512x128 (P1-P2, L1-L5), {level} | C, gcc -O3 -march={l} (`tools/perf/frame.c`), "
        f"bit-identical on {frames} frames | {ir[f'ours_{l}']:,.0f} | {ir[f'c_{l}']:,.0f} | **{ratio_ir:.3f}** | "
        f"{statistics.median(ratios):.2f} ({min(ratios):.2f}-{max(ratios):.2f}) |"
    )
for l in law_out.splitlines():
    if not l.startswith("law"):
        continue
    # tools/eigen_law/run.sh's row: item, then Rust, Eigen x86-64 and Eigen native medians (ns,
    # each followed by its rounds in brackets), then Rust/Eigen x86-64 and Rust/Eigen native.
    f = re.sub(r"\[[^\]]*\]", "", l).split()
    rows.append(
        f"| `{f[0]}` (`tools/eigen_law`) | C++17 Eigen 3.4 g++ -O3, -march=x86-64 / -march=native, "
        f"within 1e-9 of ours on 4096 cases | — | — | — | **{f[4]}** / {f[5]} (back to back) |"
    )
table = "\n".join([
    f"Generated by `tools/perf/run.sh` on {when}, commit `{commit}`, CPU: {cpu}.",
    f"Instruction counts: callgrind, the frame function alone, per frame over {frames} frames. Time: median of",
    f"{rounds} per-round ratios of the per-call medians, ours and the reference run alternately (range in brackets).",
    "",
    "| path | reference (same scope, checked equal first) | ours, instructions | reference, instructions | ours / reference, instructions | ours / reference, time |",
    "| --- | --- | ---: | ---: | ---: | ---: |",
    *rows,
])
print(table)
if doc == "1":
    path = "docs/performance.md"
    text = open(path).read()
    begin, end = "<!-- perf:begin -->", "<!-- perf:end -->"
    if begin not in text or end not in text:
        sys.exit(f"error: {path} has no {begin} ... {end} markers")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    open(path, "w").write(head + begin + "\n" + table + "\n" + end + tail)
    print(f"==> wrote the table into {path}")
if failed:
    sys.exit(f"error: ours is above {slack}x the C reference's instructions at: {', '.join(failed)}")
EOF
