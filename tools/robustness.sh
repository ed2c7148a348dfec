#!/usr/bin/env bash
# The robustness table of docs/experiments.md: the static roll and the Y scan (5 trials, seeds
# 1-5) under the paper preset and our preset, in the nominal world and with one change each.
# Usage: tools/robustness.sh [OUT_DIR]   (default ./contactus-robustness; about 3 minutes)
set -euo pipefail
out=${1:-contactus-robustness}
bin=${CONTACTUS_BIN:-target/release/contactus}
[ -x "$bin" ] || cargo build --release -p contactus
mkdir -p "$out"
variants=(
  "nominal|"
  "phantom x2|--phantom-stiffness 2"
  "phantom x0.5|--phantom-stiffness 0.5"
  "friction x0.5|--friction 0.5"
  "friction x2|--friction 2"
  "latency 40 ms|--latency-ms 40"
  "latency 200 ms|--latency-ms 200"
  "frame loss 10 %|--frame-loss 0.1"
)
printf '%s\n' "variant,preset,position_rmse_mm,lowest_point_rmse_mm,roll_rmse_deg,peak_excess_n,plate_rmse_n,plate_min_n,plate_max_n,scan_y_along_mm,scan_y_lowest_along_mm,faults,tau_max_hits" > "$out/robustness.csv"
for v in "${variants[@]}"; do
  name=${v%%|*}; args=${v#*|}
  for preset in paper contactus; do
    d="$out/$(echo "$name-$preset" | tr ' %.' '__p')"
    # shellcheck disable=SC2086
    "$bin" experiment static --mode proposed --preset "$preset" $args --out "$d/static" > /dev/null 2>&1
    # shellcheck disable=SC2086
    "$bin" experiment scan --axis y --preset "$preset" $args --out "$d/scan" > /dev/null 2>&1
    python3 - "$d" "$name" "$preset" >> "$out/robustness.csv" <<'PY'
import json, sys
d, name, preset = sys.argv[1:]
s = json.load(open(f"{d}/static/metrics.json"))
c = json.load(open(f"{d}/scan/metrics.json"))
p, y = s["proposed"], c["y"]
faults = len(s["run"]["faults"]) + len(c["run"]["faults"])
hits = s["run"]["torque_limit_hits"] + c["run"]["torque_limit_hits"]
vals = [p["position_rmse_mm"], p["lowest_point_rmse_mm"], p["roll_rmse_deg"], p["peak_excess_n"],
        p["plate_rmse_n"], p["plate_min_n"], p["plate_max_n"], y["along_rmse_mm"],
        y["lowest_point"]["along_rmse_mm"]]
print(",".join([name, preset] + [f"{v:.3f}" for v in vals] + [str(faults), str(hits)]))
PY
  done
done
column -s, -t < "$out/robustness.csv"
