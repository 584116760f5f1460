#!/usr/bin/env bash
# The serial part of the fault-injection campaign (RELIABILITY.md): the leader-fault campaign
# scenario with every robot on serial:// behind `shoal firmware-emu` (one pty per robot, the
# scenario's world behind them) and link faults injected by the emulator, run with
# `shoal run --realtime` (the robots' physics moves with the wall clock, so each run takes
# about 2.5 minutes: this runs a few seeds, not a hundred). The runner's own world only
# carries the clock here, so where the robots really ended comes from the emulator
# (`--truth-out`), as in tests/tests/serial_mission.rs.
#
#   bash scripts/campaign-serial.sh                 # seeds 1..3 -> runs/campaign-serial/
#   SEEDS=5 LINK_FAULTS="--drop-rate 0.001" bash scripts/campaign-serial.sh
#   REPORT_ONLY=1 bash scripts/campaign-serial.sh   # the table again from OUT's runs
#
# A run passes when the formation completes (DONE), the leader fault is detected, a new
# leader takes over, and every robot without a fault ends (emulator truth) within
# goal tolerance + 0.3 m + its rank x line spacing of the goal.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

seeds="${SEEDS:-3}"
first="${FIRST_SEED:-1}"
out="${OUT:-runs/campaign-serial}"
scenario="${SCENARIO:-scenarios/campaign/leader-fault.toml}"
# Byte faults in both directions, one 2 s unplug of every robot at 45 s (host link timeout,
# failsafe, reconnect) and one 0.3 s stall of the robots' output at 90 s.
faults="${LINK_FAULTS:---drop-rate 0.0005 --bit-flip-rate 0.0005 --dup-rate 0.0002 --unplug 45:2 --stall 90:0.3}"
shoal="${SHOAL:-${CARGO_TARGET_DIR:-target}/release/shoal}"
if [ -z "${SHOAL:-}" ] && [ -z "${REPORT_ONLY:-}" ]; then
    cargo build --release -p tools --bin shoal
fi
mkdir -p "$out"

for ((seed = first; seed < first + seeds; seed++)); do
    [ -n "${REPORT_ONLY:-}" ] && break
    dir="$out/seed-$seed"
    rm -rf "$dir"
    mkdir -p "$dir"
    echo "== seed $seed: firmware-emu $faults" >&2
    # shellcheck disable=SC2086
    "$shoal" firmware-emu --scenario "$scenario" --seed "$seed" --team --baud 921600 \
        --print url --link-dir "$dir/dev" --truth-out "$dir/truth.json" $faults \
        >"$dir/urls.txt" 2>"$dir/emu.log" &
    emu=$!
    for _ in $(seq 100); do
        [ "$(wc -l <"$dir/urls.txt")" -ge 3 ] && break
        sleep 0.1
    done
    # The scenario with backend = <url> in each [[robots]] entry.
    python3 - "$scenario" "$dir/urls.txt" "$dir/scenario.toml" <<'PY'
import sys
text, urls = open(sys.argv[1]).read().splitlines(), open(sys.argv[2]).read().split()
out, section = [], ""
for line in text:
    if line.startswith("["):
        section = line.strip()
    out.append(line)
    if section == "[[robots]]" and line.startswith("id = "):
        out.append(f'backend = "{urls[int(line[5:].strip())]}"')
open(sys.argv[3], "w").write("\n".join(out) + "\n")
PY
    "$shoal" run "$dir/scenario.toml" --seed "$seed" --realtime --no-plot --out "$dir/run" \
        >"$dir/run.txt" 2>"$dir/run.log" || echo "seed $seed: shoal run failed" >&2
    kill -INT "$emu" 2>/dev/null || true
    wait "$emu" 2>/dev/null || true
done

python3 - "$out" "$first" "$seeds" "$faults" <<'PY' | tee "$out/campaign-serial.md"
import json, math, os, re, sys
out, first, n, faults = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
print("| seed | complete | fault injected s | detected s (by) | new leader | robots at their place (truth) | emulator: crc errors / bytes dropped / flipped / unplugs | pass |")
print("|---|---|---|---|---|---|---|---|")
passed = 0
for seed in range(first, first + n):
    d = os.path.join(out, f"seed-{seed}")
    try:
        s = json.load(open(os.path.join(d, "run", "summary.json")))
        truth = json.load(open(os.path.join(d, "truth.json")))
    except (OSError, ValueError) as e:
        print(f"| {seed} | error: {e} | | | | | | no |")
        continue
    goal, tol = [20.0, 0.0], 0.3
    healthy = sorted(
        math.dist(r["position_in_world_m"][:2], goal)
        for r in truth["robots"] if not r["propulsion_failed"]
    )
    places = all(dd <= tol + 0.3 + k * 1.0 for k, dd in enumerate(healthy))
    f = s["faults"][0] if s["faults"] else {}
    changes = (s.get("formation") or {}).get("leader_changes", [])
    new_leader = next((c["to"] for c in changes if c["from"] == f.get("robot")), None)
    crc = drop = flip = unplug = 0
    for line in open(os.path.join(d, "emu.log")):
        m = re.search(r"crc_errors (\d+).*bits (\d+) dropped (\d+).*unplugs (\d+)", line)
        if m:
            crc += int(m[1]); flip += int(m[2]); drop += int(m[3]); unplug += int(m[4])
    ok = s["complete"] and f.get("detected_s") is not None and new_leader is not None and places
    passed += ok
    dists = ", ".join(f"{x:.2f}" for x in healthy)
    print(f"| {seed} | {s['complete']} | {f.get('injected_s', 0):.1f} | "
          f"{f['detected_s'] if f.get('detected_s') is not None else '-'} ({f.get('detected_by')}) | {new_leader} | "
          f"{'yes' if places else 'no'} ({dists} m) | {crc} / {drop} / {flip} / {unplug} | {'yes' if ok else 'no'} |")
print(f"\n{passed}/{n} passed; link faults: `{faults}`; baud 921600, realtime.")
PY
