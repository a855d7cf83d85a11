#!/usr/bin/env bash
# The biocosim benchmarks (docs/benchmarks.md): Dask sweep speed-up and overhead,
# biocosim.run against cosim run. Prints a table and writes target/bench/biocosim.txt.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo run -q --release -p fmu-package
exec .venv/bin/python scripts/bench_biocosim.py
