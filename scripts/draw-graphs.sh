#!/usr/bin/env bash
# Draws every shipped pipeline's graph into docs/graphs/<name>.png with Graphviz, from
# `robotd graph --pipeline <name> --dot`, for the README. Run it after changing a pipeline.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
command -v dot >/dev/null || { echo "draw-graphs: Graphviz's dot is missing (scripts/setup.sh installs it)" >&2; exit 2; }
cargo build --quiet --manifest-path "$root/Cargo.toml"
mkdir -p "$root/docs/graphs"
# The data directory's pipelines, and those built into robotd (controller, reach, joint-limits).
for name in $(basename -s .toml "$root"/pipelines/*.toml) controller reach joint-limits; do
  "$root/target/debug/robotd" --data "$root" graph --pipeline "$name" --dot \
    | dot -Tpng -Gdpi=110 -o "$root/docs/graphs/$name.png"
  echo "docs/graphs/$name.png"
done
