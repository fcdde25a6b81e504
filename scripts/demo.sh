#!/usr/bin/env bash
# The main job: tune both estimators on the built-in synthetic bins (no files needed) for every object
# type of the paper, print default vs tuned success, and say where the configs and reports went.
# Extra arguments go to `grasptune tune` (e.g. --trials 80 --scenes 60).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked --quiet
exec ./target/release/grasptune tune --object all --scenes 32 --trials 24 --jobs 2 --seed 0 --out reports "$@"
