#!/usr/bin/env bash
# Sets up what is missing, builds robotd in release mode and runs it with the given arguments.
#   ./run.sh run --robot mybot-ksr --task pour
# rerun's recordings (the cargo feature `rerun`, about 200 crates more to build) are built in
# when the command asks for one: --rerun or --rerun-connect.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")"
scripts/setup.sh
[[ -x "$HOME/.cargo/bin/cargo" ]] && export PATH="$HOME/.cargo/bin:$PATH"
features=()
for a in "$@"; do
  case "$a" in
    --rerun | --rerun=* | --rerun-connect | --rerun-connect=*) features=(--features rerun) ;;
  esac
done
cargo build --release --quiet "${features[@]}"
exec target/release/robotd "$@"
