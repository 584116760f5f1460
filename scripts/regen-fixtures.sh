#!/usr/bin/env bash
# Regenerates the recorded replay fixtures: for every scenario tests/fixtures/replay/NAME.toml,
# `shoal run` writes tests/fixtures/replay/NAME.lcmlog, which then has to pass
# `shoal replay --module planner`, `--module formation` and `--resim` (tests/tests/replay_fixtures.rs
# runs the same checks).
#
# Run it when planner, formation, driver or sim behaviour changes on purpose, then review what
# changed before committing the new logs, e.g. with the summary printed here and
# `shoal log info tests/fixtures/replay/NAME.lcmlog`. Honours CARGO_TARGET_DIR.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
dir=tests/fixtures/replay

cargo build -p tools --bin shoal
shoal="${CARGO_TARGET_DIR:-$root/target}/debug/shoal"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT

for scenario in "$dir"/*.toml; do
    name="$(basename "$scenario" .toml)"
    echo "== $name"
    "$shoal" run "$scenario" --out "$tmp/$name" --no-plot >"$tmp/$name.txt"
    grep -E "result|mode switch|leader change|fault|messages logged" "$tmp/$name.txt" || true
    cp "$tmp/$name/run.lcmlog" "$dir/$name.lcmlog"
    for check in "--module planner" "--module formation" "--resim"; do
        # shellcheck disable=SC2086
        "$shoal" replay "$dir/$name.lcmlog" $check
    done
done
du -ch "$dir"/*.lcmlog | tail -1
