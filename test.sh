#!/usr/bin/env bash
# Sets up what is missing, then runs the whole test suite (unit, scenario and CLI tests).
# The tests build the release profile, the build `./run.sh` makes, so that the binary the CLI
# tests run is the release binary. cargo-nextest runs each test in a process of its own across
# all the test binaries at once, which keeps every core busy while the long scenario tests run;
# without it, cargo test. The feature `rerun` is on, so the .rrd recordings are tested too.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")"
scripts/setup.sh
[[ -x "$HOME/.cargo/bin/cargo" ]] && export PATH="$HOME/.cargo/bin:$PATH"
if cargo nextest --version >/dev/null 2>&1; then
    exec cargo nextest run --release --locked --no-fail-fast --features rerun
fi
exec cargo test --release --locked --no-fail-fast --features rerun
