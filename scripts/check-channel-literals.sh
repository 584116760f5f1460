#!/usr/bin/env bash
# No channel-name literal outside lcm-types: Rust code names shoal's channels through
# `lcm_types::channels` (`channels::POSE.name(id)`, `channels::GOAL.name()`, `.prefix()`,
# `.pattern()`; docs/channels.md), never as a `"SHOAL_..."` string.
#
# Fails (exit 1, one `file:line: text` per hit) on a string literal starting with `"SHOAL_` in a
# `.rs` file outside `lcm-types/` (the one place that spells the names). Not counted:
#   - comment lines (`//`, `///`, `//!`): prose and doc examples may name channels;
#   - a line that carries a marker `// channel-literal: <reason>`, or sits right under a
#     comment line that does: a deliberate `SHOAL_` string that is not a channel name or must
#     stay spelled out (an environment variable, message prose, malformed test data);
#   - target directories (`target/`, and $CARGO_TARGET_DIR if it lies inside the repository).
#
# Usage: scripts/check-channel-literals.sh   (from anywhere; checks the repository it is in)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

prune=(-name target -o -name .git -o -path ./lcm-types)
if [[ -n "${CARGO_TARGET_DIR:-}" ]]; then
    target_dir="$(cd "$CARGO_TARGET_DIR" 2>/dev/null && pwd || true)"
    if [[ -n "$target_dir" && "$target_dir" == "$root"/* ]]; then
        prune+=(-o -path "./${target_dir#"$root"/}")
    fi
fi

files=()
while IFS= read -r -d '' f; do
    files+=("${f#./}")
done < <(find . \( "${prune[@]}" \) -prune -o -type f -name '*.rs' -print0 | sort -z)

if ((${#files[@]} == 0)); then
    echo "check-channel-literals: no Rust files found under $root" >&2
    exit 1
fi

hits="$(awk '
    FNR == 1 { prev_marker = 0 }
    {
        comment = ($0 ~ /^[[:space:]]*\/\//)
        marker = ($0 ~ /\/\/[[:space:]]*channel-literal:[[:space:]]*[^[:space:]]/)
        if (!comment && index($0, "\"SHOAL_") > 0 && !marker && !prev_marker) {
            line = $0
            sub(/^[[:space:]]+/, "", line)
            printf "%s:%d: %s\n", FILENAME, FNR, line
        }
        # A marker on a comment-only line covers the line below it.
        prev_marker = (comment && marker)
    }
' "${files[@]}")"

if [[ -n "$hits" ]]; then
    echo "$hits"
    n="$(printf '%s\n' "$hits" | wc -l)"
    echo >&2
    echo "check-channel-literals: $n channel-name literal(s) outside lcm-types." >&2
    echo "  Name the channel through lcm_types::channels (channels::POSE.name(id), channels::GOAL.name()," >&2
    echo "  .prefix(), .pattern()); for a deliberate SHOAL_ string that is not a channel name, add" >&2
    echo "  '// channel-literal: <reason>' on the line or on a comment line right above it." >&2
    exit 1
fi
echo "check-channel-literals: ok (${#files[@]} Rust files outside lcm-types)"
