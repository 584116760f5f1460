#!/usr/bin/env bash
# Bounded, reproducible fuzzing smoke run (docs/fuzzing.md), part of scripts/test.sh (CI): builds
# every cargo-fuzz target in fuzz/, then runs each one as a single libFuzzer process with a fixed
# seed (FUZZ_SEED, default 1) for a fixed number of inputs (FUZZ_RUNS, default a per-target count
# of about 10 s on a 2-core machine) over the committed corpus and the regression artifacts,
# capped at FUZZ_SECONDS (default 30) per target so a slow machine still ends in bounded time.
# Fails on any crash, panic, timeout (>10 s for one input) or out-of-memory (>2 GiB).
#
#   bash scripts/fuzz-smoke.sh                              # all targets, the CI run
#   FUZZ_RUNS=-1 FUZZ_SECONDS=60 bash scripts/fuzz-smoke.sh lcm_parser   # longer, time-bounded
#   FUZZ_SEED=7 bash scripts/fuzz-smoke.sh serial_frame     # another mutation sequence
#
# The seed fixes libFuzzer's mutation sequence (one process, no -jobs); coverage feedback still
# varies by a few edges between runs (nondeterminism in the code under test), and hitting the
# FUZZ_SECONDS cap on a loaded machine makes the number of inputs vary. A failing input is
# saved and replays on its own.
# Stable toolchain: RUSTC_BOOTSTRAP=1 lets cargo-fuzz pass its -Z sanitizer flags. If the
# AddressSanitizer build fails, the run falls back to `--sanitizer none` (said in the summary).
# New corpus entries go to a temporary directory: the committed corpus is never modified.
# A failing input is copied to fuzz/artifacts/<target>/ (ignored by git).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root/fuzz"

seconds="${FUZZ_SECONDS:-30}"
seed="${FUZZ_SEED:-1}"
# Inputs per target (libFuzzer -runs, the initial corpus included): about 10 s each under ASan on
# the 2-core CI machine (exec/s figures in docs/fuzzing.md).
default_runs() {
    case "$1" in
        lcm_parser) echo 20000 ;;
        generated_decode) echo 500000 ;;
        dynamic_codec) echo 180000 ;;
        lcmlog_reader) echo 15000 ;;
        serial_frame) echo 35000 ;;
        scenario_toml) echo 40000 ;;
        *) echo 10000 ;;
    esac
}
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
triple="$(rustc -vV | sed -n 's/^host: //p')"
target_dir="${CARGO_TARGET_DIR:-$root/fuzz/target}"
bin_dir="$target_dir/$triple/release"
for t in "${targets[@]}"; do
    if [ ! -x "$bin_dir/$t" ]; then
        echo "!! $bin_dir/$t was not built"
        exit 1
    fi
done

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
    runs_n="${FUZZ_RUNS:-$(default_runs "$t")}"
    echo "== $t: -seed=$seed -runs=$runs_n (at most ${seconds}s) over ${dirs[*]:1}"
    t0=$SECONDS
    rc=0
    # The binary built above, run directly: `cargo fuzz run` would check (and, if any source
    # changed meanwhile, rebuild) the whole crate before every target.
    "$bin_dir/$t" "${dirs[@]}" \
        -seed="$seed" -runs="$runs_n" -max_total_time="$seconds" \
        -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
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
        echo "   or the whole run again: FUZZ_SEED=$seed bash scripts/fuzz-smoke.sh $t"
    fi
done

echo
echo "== fuzz smoke summary (sanitizer: $sanitizer, seed $seed, at most ${seconds}s per target, build ${build_s}s," \
    "total $((SECONDS - start))s)"
printf '%s\n' "${summary[@]}"
if [ "${#failed[@]}" -gt 0 ]; then
    echo "FAILED: ${failed[*]}"
    exit 1
fi
echo "all ${#targets[@]} targets ran clean"
