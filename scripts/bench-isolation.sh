#!/usr/bin/env bash
# What running an FMU in a worker process of its own (`--isolate`, isolation =
# "process") costs per step: the same bare run in process and isolated, in the
# same run, alternating, best of three each, for the test C FMU (master/fixtures/
# cfmu compiled -O2: a doStep of a few ns, so the figure is the isolation's own)
# and the musculotendon FMU (a doStep of about 0.7 us). Results are decimated
# (--output-interval 1 s) so that writing them is not what is measured. Prints the
# wall times, their ratio and the cost per step (docs/benchmarks.md).
#
#   bash scripts/bench-isolation.sh [steps]
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
steps=${1:-200000}
bash scripts/setup.sh >/dev/null
cargo build -q --release -p cosim
cargo run -q --release -p fmu-package >/dev/null
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
stop=$(python3 -c "print($steps * 1e-3)")

mkdir -p "$work/minimal/binaries/linux64"
cc -shared -fPIC -O2 -o "$work/minimal/binaries/linux64/minimal.so" master/fixtures/cfmu/minimal.c
cp master/fixtures/cfmu/modelDescription.xml "$work/minimal/"
python3 -c "import shutil, sys; shutil.make_archive(sys.argv[1], 'zip', sys.argv[2])" \
  "$work/minimal" "$work/minimal"
mv "$work/minimal.zip" "$work/minimal.fmu"

once() {
  local s e
  s=$(date +%s.%N)
  "$root/target/release/cosim" --cache "$work/cache" run "$1" --start-time 0 --stop-time "$stop" \
    --step 1e-3 --output-interval 1 -o "$work/out.csv" -q "${@:2}"
  e=$(date +%s.%N)
  python3 -c "print($e - $s)"
}

echo "steps: $steps (1 ms each), results every 1000 steps; best of 3, alternating"
printf '%-16s %12s %12s %8s %14s\n' FMU "in process" isolated ratio "cost per step"
for fmu in "$work/minimal.fmu" target/fmus/musculotendon.fmu; do
  once "$fmu" >/dev/null # unpack into the cache first
  a=(); b=()
  for _ in 1 2 3; do
    a+=("$(once "$fmu")")
    b+=("$(once "$fmu" --isolate)")
  done
  python3 - "$(basename "$fmu" .fmu)" "$steps" "${a[*]}" "${b[*]}" <<'PY'
import sys
name, steps = sys.argv[1], int(sys.argv[2])
a = min(map(float, sys.argv[3].split()))
b = min(map(float, sys.argv[4].split()))
print(f"{name:16} {a:10.3f} s {b:10.3f} s {b / a:7.2f}x {1e6 * (b - a) / steps:10.2f} us")
PY
done
