#!/usr/bin/env bash
# Screenshot of a recording in the real Rerun viewer on a machine with no GPU (docs/review.md).
# Needs Debian's xvfb, mesa-vulkan-drivers, imagemagick and xdotool.
# Usage: scripts/review_screenshot.sh FILE.rrd OUT.png [WAIT_S] [CLICK_X CLICK_Y]
# Xvfb runs with the Composite extension disabled (-extension Composite): with it, captures are black.
set -euo pipefail
rrd=$1 out=$2 wait_s=${3:-25}
display=:97
Xvfb $display -screen 0 1600x1000x24 -extension Composite >/dev/null 2>&1 &
xvfb=$!
trap 'kill $viewer $xvfb 2>/dev/null || true' EXIT
sleep 2
DISPLAY=$display "$(dirname "$0")/../.venv/bin/rerun" "$rrd" >/dev/null 2>&1 &
viewer=$!
sleep "$wait_s"
if [ $# -ge 5 ]; then
  DISPLAY=$display xdotool mousemove "$4" "$5" click 1
  sleep 4
fi
DISPLAY=$display import -window root "$out"
echo "wrote $out"
