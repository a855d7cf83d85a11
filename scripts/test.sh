#!/usr/bin/env bash
# Every test of the project: Rust unit, integration and doc tests (including the
# packaged FMUs loaded by path), then the fmpy interop tests on the packaged FMUs.
# A failing test binary does not stop the others (--no-fail-fast), nor the Python
# tests; the exit status is non-zero if anything failed.
set -euo pipefail
cd "$(dirname "$0")/.."
# The Python package from the debug build the tests make anyway (setup.sh).
BIOCOSIM_PROFILE=dev bash scripts/setup.sh
cargo build --workspace --all-targets
cargo run -q -p fmu-package
status=0
cargo test --workspace --no-fail-fast || status=$?
.venv/bin/python -m pytest -q tests/python || status=$?
exit $status
