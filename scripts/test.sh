#!/usr/bin/env bash
# The project's one test command: every Rust test of the workspace (unit, integration, doc tests),
# then the Python bindings' tests (a venv in python/.venv, the extension built by maturin).
# Tests that read the real frames in ../shared/data skip with a message when that folder is absent.
set -euo pipefail
cd "$(dirname "$0")/.."
root="$PWD"
# Build products: an exported CARGO_TARGET_DIR (a worktree's own) or the repository's target/.
target_dir="${CARGO_TARGET_DIR:-$root/target}"
export CARGO_TERM_COLOR="${CARGO_TERM_COLOR:-never}"
# Property tests draw their cases from this seed, so the suite gives the same verdict on every run
# (failures found are kept in proptest-regressions/ and replayed first). Set another to explore.
export PROPTEST_RNG_SEED="${PROPTEST_RNG_SEED:-20261218}"

# The bindings' venv comes first: pyo3's build script reads which Python it builds for from the
# environment, and `maturin develop` sets PYO3_PYTHON and PYO3_ENVIRONMENT_SIGNATURE. Exporting the
# same values for `cargo test` lets maturin reuse pyo3, numpy and the bindings as cargo built them
# (otherwise they compile twice, about a minute of CI).
venv="$root/python/.venv"
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
# optuna, scipy and matplotlib: for the quick run of python/bench/compare_tuners.py (skipped without them);
# psycopg and optuna-dashboard: Optuna's own tools reading and joining a `tune --storage` study.
"$venv/bin/pip" install --quiet --disable-pip-version-check "maturin>=1.9.4,<2" numpy pytest optuna scipy matplotlib \
    "psycopg[binary]" optuna-dashboard
# The shared-study tests start throwaway PostgreSQL clusters of their own: the server package must be
# there (installed if absent), and a test that cannot start one fails instead of skipping.
bash scripts/pg_cluster.sh install
export GRASPTUNE_PG_REQUIRED=1
export VIRTUAL_ENV="$venv"
export PYO3_PYTHON="$venv/bin/python"
PYO3_ENVIRONMENT_SIGNATURE="$("$PYO3_PYTHON" -c "import platform, struct, sys; print('{}-{}.{}-{}bit'.format(platform.python_implementation().lower(), sys.version_info[0], sys.version_info[1], struct.calcsize('P') * 8))")"
export PYO3_ENVIRONMENT_SIGNATURE

cargo test --workspace --all-targets --locked
cargo test --workspace --doc --locked

# Python: the bindings are a workspace member built with the same features and dev profile, so
# `maturin develop` reuses what the Rust tests built.
CARGO_TARGET_DIR="$target_dir" "$venv/bin/maturin" develop --quiet -m python/Cargo.toml
# The CLI-comparison tests run the binary that cargo test built.
GRASPTUNE_BIN="$target_dir/debug/grasptune" "$venv/bin/pytest" -q python/tests
