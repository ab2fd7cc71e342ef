#!/usr/bin/env bash
# Sets up what is missing, builds robotd in release mode (with rerun recordings, the feature
# `rerun`) and runs it with the given arguments.
#   ./run.sh run --robot mybot-ksr --task pour
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")"
scripts/setup.sh
[[ -x "$HOME/.cargo/bin/cargo" ]] && export PATH="$HOME/.cargo/bin:$PATH"
cargo build --release --quiet --features rerun
exec target/release/robotd "$@"
