#!/usr/bin/env bash
# The main job: set up the machine, build shoal (release) and run the paper's three-robot
# mission (triangle formation, obstacle field -> line, leader fault) on the simulator.
# Extra arguments go to `shoal run` (e.g. --seed 7, --realtime, --lcm-url udpm://239.255.76.67:7667?ttl=0).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

bash scripts/setup.sh
cargo build --release -p tools --bin shoal

scenario="${SCENARIO:-scenarios/three-robots.toml}"
out="${OUT:-runs/$(basename "$scenario" .toml)}"
# The default directory is this script's own: a new run replaces it whole (--force).
force=(); [ -z "${OUT:-}" ] && force=(--force)
./target/release/shoal run "$scenario" --out "$out" "${force[@]}" "$@"

echo
echo "run directory: $out"
echo "  log:     $out/run.lcmlog   (replay: lcm-logplayer $out/run.lcmlog; inspect: shoal log info $out/run.lcmlog)"
echo "  summary: $out/summary.json"
echo "  plot:    $out/plot.svg, $out/plot.png"
