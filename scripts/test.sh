#!/usr/bin/env bash
# Every test of the project: Rust unit, integration and doc tests (including the
# packaged FMUs loaded by path), then the fmpy interop tests on the packaged FMUs.
# A failing test binary does not stop the others (--no-fail-fast), nor the Python
# tests; the exit status is non-zero if anything failed.
set -euo pipefail
cd "$(dirname "$0")/.."
# Each stage's wall time when it ends (CI's budget is in these lines).
stage_began=$SECONDS
stage() {
  echo "test.sh: $1: $((SECONDS - stage_began)) s" >&2
  stage_began=$SECONDS
}
# The Python package from the debug build the tests make anyway (setup.sh).
BIOCOSIM_PROFILE=dev bash scripts/setup.sh
stage "set-up"
cargo build --workspace --all-targets
stage "build"
cargo run -q -p fmu-package
stage "packaging (linux64 with zig, win64)"
# The tests take the FMUs as just packaged instead of packaging again in each test
# binary (fmu_package::PACKAGED_ENV).
export FMU_PACKAGE_DONE=1
status=0
cargo test --workspace --no-fail-fast || status=$?
stage "Rust tests"
.venv/bin/python -m pytest -q tests/python || status=$?
stage "Python tests"
exit $status
