#!/usr/bin/env bash
# The project's one test command: every Rust test of the workspace (unit, integration, doc tests).
# Tests that read the real frames in ../shared/data skip with a message when that folder is absent.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TERM_COLOR="${CARGO_TERM_COLOR:-never}"
cargo test --workspace --all-targets --locked
cargo test --workspace --doc --locked
