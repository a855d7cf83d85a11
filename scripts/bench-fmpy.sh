#!/usr/bin/env bash
# cosim against fmpy on the same FMU, in the same run: 10^6 steps of 1 ms with every
# output of every step written to a CSV file, best of three each, for the test C FMU
# (master/fixtures/cfmu, compiled -O2: a doStep of a few ns, so the figures are the
# masters' own) and for the musculotendon FMU (a doStep of 0.7 us). cosim runs the
# FMU alone (`cosim run X.fmu`), fmpy with simulate_fmu and write_csv. Prints both
# wall times and their ratio (docs/benchmarks.md).
#
#   bash scripts/bench-fmpy.sh [steps]
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
steps=${1:-1000000}
bash scripts/setup.sh >/dev/null
cargo build -q --release -p cosim
cargo run -q --release -p fmu-package >/dev/null
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
stop=$(python3 -c "print($steps * 1e-3)")

# The test C FMU as an archive.
mkdir -p "$work/minimal/binaries/linux64"
cc -shared -fPIC -O2 -o "$work/minimal/binaries/linux64/minimal.so" master/fixtures/cfmu/minimal.c
cp master/fixtures/cfmu/modelDescription.xml "$work/minimal/"
python3 -c "import shutil, sys; shutil.make_archive(sys.argv[1], 'zip', sys.argv[2])" \
  "$work/minimal" "$work/minimal"
mv "$work/minimal.zip" "$work/minimal.fmu"

best() { sort -g | head -1; }

bench() {
  local fmu=$1 c f
  c=$(for _ in 1 2 3; do
    s=$(date +%s.%N)
    "$root/target/release/cosim" run "$fmu" --start-time 0 --stop-time "$stop" --step 1e-3 \
      -o "$work/cosim.csv" -q
    e=$(date +%s.%N)
    python3 -c "print($e - $s)"
  done | best)
  f=$(for _ in 1 2 3; do
    "$root/.venv/bin/python" -c '
import sys, time
from fmpy import simulate_fmu
from fmpy.util import write_csv
stop, out, fmu = float(sys.argv[1]), sys.argv[2], sys.argv[3]
t = time.perf_counter()
result = simulate_fmu(fmu, start_time=0, stop_time=stop, step_size=1e-3,
                      output_interval=1e-3, fmi_type="CoSimulation")
write_csv(out, result)
open(out + ".time", "w").write(str(time.perf_counter() - t))
' "$stop" "$work/fmpy.csv" "$fmu" >/dev/null
    cat "$work/fmpy.csv.time"; echo
  done | best)
  python3 -c '
import sys
c, f, rows, frows, name = float(sys.argv[1]), float(sys.argv[2]), sys.argv[3], sys.argv[4], sys.argv[5]
print(f"{name}: cosim {c:.2f} s ({rows} rows), fmpy {f:.2f} s ({frows} rows): cosim is {f / c:.0f}x faster")
' "$c" "$f" "$(($(wc -l <"$work/cosim.csv") - 1))" "$(($(wc -l <"$work/fmpy.csv") - 1))" "$(basename "$fmu")"
}

bench "$work/minimal.fmu"
bench "$root/target/fmus/musculotendon.fmu"
