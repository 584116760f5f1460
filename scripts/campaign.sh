#!/usr/bin/env bash
# The fault-injection campaign (RELIABILITY.md): `shoal eval` over many seeds of every scenario
# in scenarios/campaign/ (or of the scenarios given as arguments), then one markdown table.
#
#   bash scripts/campaign.sh                          # 100 seeds each, 1 job -> runs/campaign/
#   SEEDS=20 JOBS=2 bash scripts/campaign.sh scenarios/campaign/leader-fault.toml
#
# Outputs: OUT/<name>/eval.json (aggregate), OUT/<name>/summaries/seed-N.json, OUT/<name>.txt
# (the eval table), OUT/campaign.md (one row per campaign, then the failed seeds).
# Every run is deterministic per seed; only the wall times vary.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

seeds="${SEEDS:-100}"
jobs="${JOBS:-1}"
first="${FIRST_SEED:-1}"
out="${OUT:-runs/campaign}"
shoal="${SHOAL:-${CARGO_TARGET_DIR:-target}/release/shoal}"
if [ -z "${SHOAL:-}" ]; then
    cargo build --release -p tools --bin shoal
fi

if [ "$#" -gt 0 ]; then
    scenarios=("$@")
else
    scenarios=(scenarios/campaign/*.toml)
fi

mkdir -p "$out"
table="$out/campaign.md"
failed="$out/failed.md"
: >"$failed"
header_done=0
for s in "${scenarios[@]}"; do
    name="$(basename "$s" .toml)"
    echo "== $name: $seeds seeds from $first, $jobs job(s)" >&2
    "$shoal" eval "$s" --force --seeds "$seeds" --first-seed "$first" --jobs "$jobs" --out "$out/$name" \
        >"$out/$name.txt" 2>"$out/$name.log"
    if [ "$header_done" -eq 0 ]; then
        head -n 2 "$out/$name/eval.md" >"$table"
        header_done=1
    fi
    tail -n 1 "$out/$name/eval.md" >>"$table"
    # Failed seeds with their reasons (the eval table lists them as "failed seed N reason").
    if grep -q "failed seed\|error seed" "$out/$name.txt"; then
        {
            echo "- **$name**:"
            grep "failed seed\|error seed" "$out/$name.txt" | sed -E 's/^ +/  - /'
        } >>"$failed"
    fi
done
{
    echo
    echo "Seeds $first..$((first + seeds - 1)), $jobs job(s); \`shoal eval\` tables in $out/<name>.txt."
    if [ -s "$failed" ]; then
        echo
        echo "Failed seeds:"
        echo
        cat "$failed"
    fi
} >>"$table"
cat "$table"
