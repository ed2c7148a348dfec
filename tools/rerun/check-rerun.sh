#!/usr/bin/env bash
# Opens a run log with rerun's own MCAP importer and says what rerun found in it:
#   tools/rerun/check-rerun.sh RUN.mcap [OUT.rrd]
# Converts RUN.mcap to OUT.rrd (default RUN.rrd; open it with `rerun OUT.rrd`) with
# `rerun mcap convert` and requires, in `rerun rrd stats`, the images (Image, from
# foxglove.RawImage), the transforms (Transform3D, from foxglove.FrameTransform), the events
# (TextLog, from foxglove.Log) and the cycle and measurement messages (their protobuf fields as
# one struct column each). Uses ./.venv-rerun with PyPI rerun-sdk 0.47.0 (made on first use;
# about 530 MB installed), or the `rerun` named by $RERUN.
set -euo pipefail
cd "$(dirname "$0")/../.."
log=${1:?usage: tools/rerun/check-rerun.sh RUN.mcap [OUT.rrd]}
rrd=${2:-${log%.mcap}.rrd}
rerun=${RERUN:-.venv-rerun/bin/rerun}
if [ ! -x "$rerun" ]; then
  python3 -m venv .venv-rerun
  .venv-rerun/bin/pip install --quiet rerun-sdk==0.47.0
fi
"$rerun" mcap convert "$log" -o "$rrd" 2>/dev/null
stats=$("$rerun" rrd stats "$rrd" 2>/dev/null)
for c in Image:buffer Transform3D:translation TextLog:text cycle.Cycle:message measurement.Measurement:message; do
  if ! grep -q "^$c:" <<<"$stats"; then
    echo "error: rerun found no $c in $log" >&2
    exit 1
  fi
done
echo "$rrd: rerun reads the images, transforms, events, cycles and measurements of $log"
