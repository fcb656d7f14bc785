#!/usr/bin/env bash
# Regenerates the figures that README.md and docs/ show, from the default
# `flocktune optimize` run and the obstacle scenario with Table I gains.
set -euo pipefail
cd "$(dirname "$0")/.."
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cargo run -q --release -p flocktune -- optimize --out "$tmp/optimize"
cargo run -q --release -p flocktune -- simulate --scenario paper-obstacles --out "$tmp/obstacles" >/dev/null
cp "$tmp/optimize/runs/45/snapshots.png" docs/figures/default-snapshots.png
cp "$tmp/optimize/com_error.png" docs/figures/default-com_error.png
cp "$tmp/optimize/fitness.png" docs/figures/default-fitness.png
cp "$tmp/obstacles/snapshots.png" docs/figures/obstacles-snapshots.png
cp "$tmp/obstacles/distances.png" docs/figures/obstacles-distances.png
