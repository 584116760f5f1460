#!/usr/bin/env bash
# Bounded fuzzing smoke run (docs/fuzzing.md): builds every cargo-fuzz target in fuzz/, then runs
# each one for FUZZ_SECONDS (default 20) over the committed corpus and the regression artifacts.
# Fails on any crash, panic, timeout (>10 s for one input) or out-of-memory (>2 GiB).
#
#   bash scripts/fuzz-smoke.sh                      # all targets
#   FUZZ_SECONDS=60 bash scripts/fuzz-smoke.sh lcm_parser
#
# Stable toolchain: RUSTC_BOOTSTRAP=1 lets cargo-fuzz pass its -Z sanitizer flags. If the
# AddressSanitizer build fails, the run falls back to `--sanitizer none` (said in the summary).
# New corpus entries go to a temporary directory: the committed corpus is never modified.
# A failing input is copied to fuzz/artifacts/<target>/ (ignored by git).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root/fuzz"

seconds="${FUZZ_SECONDS:-20}"
all=(lcm_parser generated_decode dynamic_codec lcmlog_reader serial_frame scenario_toml)
if [ "$#" -gt 0 ]; then targets=("$@"); else targets=("${all[@]}"); fi
export RUSTC_BOOTSTRAP=1
start=$SECONDS

if ! cargo fuzz --version >/dev/null 2>&1; then
    echo "== installing cargo-fuzz"
    cargo install cargo-fuzz --locked
fi

sanitizer="${FUZZ_SANITIZER:-address}"
echo "== cargo fuzz build (sanitizer: $sanitizer)"
if ! cargo fuzz build --sanitizer "$sanitizer"; then
    if [ "$sanitizer" = "address" ]; then
        echo "!! the AddressSanitizer build failed; retrying with --sanitizer none"
        sanitizer=none
        cargo fuzz build --sanitizer none
    else
        exit 1
    fi
fi
build_s=$((SECONDS - start))

work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
failed=()
summary=()
for t in "${targets[@]}"; do
    mkdir -p "$work/$t/new" "$work/$t/artifacts"
    dirs=("$work/$t/new")
    for d in "corpus/$t" "regressions/$t"; do
        if [ -d "$d" ]; then dirs+=("$d"); fi
    done
    extra=()
    if [ -f "$t.dict" ]; then extra+=("-dict=$t.dict"); fi
    if [ "$t" = "lcm_parser" ]; then extra+=("-dict=lcm.dict"); fi
    echo "== $t: ${seconds}s over ${dirs[*]:1}"
    t0=$SECONDS
    rc=0
    cargo fuzz run --sanitizer "$sanitizer" "$t" "${dirs[@]}" -- \
        -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
        -artifact_prefix="$work/$t/artifacts/" "${extra[@]}" >"$work/$t.log" 2>&1 || rc=$?
    runs="$(sed -n 's/^stat::number_of_executed_units: *//p' "$work/$t.log" | tail -1 || true)"
    eps="$(sed -n 's/^stat::average_exec_per_sec: *//p' "$work/$t.log" | tail -1 || true)"
    cov="$(grep -oE 'cov: [0-9]+ ft: [0-9]+' "$work/$t.log" | tail -1 || true)"
    line="$(printf '%-17s %-5s %8s runs %6s exec/s  %s  (%ss)' "$t" \
        "$([ "$rc" = 0 ] && echo ok || echo FAIL)" "${runs:-?}" "${eps:-?}" "${cov:-cov: ?}" \
        "$((SECONDS - t0))")"
    summary+=("$line")
    if [ "$rc" != 0 ]; then
        failed+=("$t")
        echo "!! $t failed (exit $rc); the end of its log:"
        tail -n 60 "$work/$t.log"
        mkdir -p "artifacts/$t"
        cp "$work/$t/artifacts/"* "artifacts/$t/" 2>/dev/null || true
        echo "!! failing inputs copied to fuzz/artifacts/$t/; reproduce with"
        echo "   RUSTC_BOOTSTRAP=1 cargo fuzz run $t fuzz/artifacts/$t/<file>   (from fuzz/)"
    fi
done

echo
echo "== fuzz smoke summary (sanitizer: $sanitizer, ${seconds}s per target, build ${build_s}s," \
    "total $((SECONDS - start))s)"
printf '%s\n' "${summary[@]}"
if [ "${#failed[@]}" -gt 0 ]; then
    echo "FAILED: ${failed[*]}"
    exit 1
fi
echo "all ${#targets[@]} targets ran clean"
