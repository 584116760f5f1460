#!/usr/bin/env bash
# Runs every shoal check: formatting, clippy, all tests (unit, black-box, cross-crate interop with the
# real lcm-gen / Python lcm / lcm-logger / Java peers), each benchmark once in test mode, and a
# bounded fuzzing smoke run (scripts/fuzz-smoke.sh).
# Installs what it needs first (scripts/setup.sh). udpm traffic only ever runs inside private
# network namespaces that the tests create themselves.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

bash scripts/setup.sh

echo "== cargo fmt --check"
cargo fmt --all -- --check

echo "== channel names: no \"SHOAL_...\" literal outside lcm-types (scripts/check-channel-literals.sh)"
bash scripts/check-channel-literals.sh

echo "== cargo clippy"
cargo clippy --workspace --all-targets --locked -- -D warnings

echo "== cargo doc (rustdoc warnings are errors: broken links, unclosed HTML)"
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --locked

echo "== cargo build (the shoal binary is used by the cross-crate tests)"
cargo build --workspace --bins --locked

echo "== cargo test"
cargo test --workspace --locked --no-fail-fast

echo "== benchmarks, once each in test mode"
cargo test --workspace --benches --locked

echo "== fuzzing (docs/fuzzing.md): a bounded, fixed-seed libFuzzer run of every target over the"
echo "   committed corpus and regression inputs (their own workspace in fuzz/)"
bash scripts/fuzz-smoke.sh
