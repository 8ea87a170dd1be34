#!/usr/bin/env bash
# The main job: set up, start the three ROS 2 nodes, sweep foot shapes through them on the three
# slopes of the paper's Fig. 7, simulate a walk, and write the figures.
#   ./scripts/demo.sh            (outputs in out/demo; OUT=dir and GRID=N to change)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST        # loopback only, always
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-0}"           # the ROS default; set it to keep the demo apart
OUT="${OUT:-out/demo}"
GRID="${GRID:-14}"
B=.venv/bin
rm -rf "$OUT"
mkdir -p "$OUT"
say() { printf 'demo: %s\n' "$*"; }

say "starting the nodes: simulator, 2 gait servers, sweep manager (log: $OUT/nodes.log)"
$B/rollover-launch ros2_ws/config/params.yaml --gait-servers 2 >"$OUT/nodes.log" 2>&1 &
LAUNCH=$!
stop_nodes() {
  if kill -0 "$LAUNCH" 2>/dev/null; then
    kill -INT "$LAUNCH" 2>/dev/null || true
    wait "$LAUNCH" 2>/dev/null || true
  fi
}
trap stop_nodes EXIT

t0=$SECONDS
say "sweep: ${GRID} x ${GRID} foot shapes (ra, rb 0.02..0.40 m) on -1.7, -2.0 and -2.2 deg, through /rollover/run_sweep"
$B/rollover sweep --ros --ra "0.02:0.40:$GRID" --rb "0.02:0.40:$GRID" \
  --slope-deg -1.7 --slope-deg -2 --slope-deg -2.2 --out "$OUT/sweep"
say "simulation: 20 steps of the nominal biped from a perturbed start"
$B/rollover simulate --steps 20 --perturb 0.01 --out "$OUT/sim"
stop_nodes
trap - EXIT
say "figures"
$B/rollover analyze "$OUT/sweep" "$OUT/sim" --out "$OUT/figures" >/dev/null
$B/rollover animate "$OUT/sim" --out "$OUT/figures/walk.gif" >/dev/null
$B/rollover gait --ra 0.363 --rb 0.363 --slope-deg -2
cat <<MSG

demo: done in $((SECONDS - t0)) s
  sweep bag (rosbag2 + MCAP):  $OUT/sweep      (rollover bag info $OUT/sweep)
  simulation bag:              $OUT/sim
  figures:                     $OUT/figures/fig4_m2deg.png  fig7.png  fig5_energy.png  fig6_cot.png  walk.gif
  tables:                      $OUT/figures/gaits.csv  steps.csv  summary.json
  the paper's full grid:       see README.md, "The paper's full grid"
MSG
