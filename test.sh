#!/usr/bin/env bash
# Sets up what is missing, then runs the whole test suite (unit, scenario and CLI tests).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")"
scripts/setup.sh
[[ -x "$HOME/.cargo/bin/cargo" ]] && export PATH="$HOME/.cargo/bin:$PATH"
exec cargo test --locked
