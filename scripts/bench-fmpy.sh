#!/usr/bin/env bash
# cosim against fmpy on the same FMU, in the same run: the musculotendon FMU for
# 10^6 steps of 1 ms with every output of every step written to a CSV file, best of
# three each. Prints both wall times and their ratio (docs/benchmarks.md).
#
#   bash scripts/bench-fmpy.sh [steps]
set -euo pipefail
cd "$(dirname "$0")/.."
steps=${1:-1000000}
bash scripts/setup.sh >/dev/null
cargo build -q --release -p cosim
cargo run -q --release -p fmu-package >/dev/null
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
stop=$(python3 -c "print($steps * 1e-3)")
cat >"$work/bench.toml" <<EOF
name = "bench"
stop = $stop
step = 1e-3
[instances.leg]
fmu = "$PWD/target/fmus/musculotendon.fmu"
[record]
output = "$work/cosim.csv"
variables = ["leg.*"]
EOF
# Only the outputs, as fmpy records by default.
outputs=$(.venv/bin/python - <<'EOF'
from fmpy import read_model_description
md = read_model_description("target/fmus/musculotendon.fmu")
print(",".join(f'"leg.{v.name}"' for v in md.modelVariables if v.causality == "output"))
EOF
)
sed -i "s|^variables = .*|variables = [$outputs]|" "$work/bench.toml"
best() { sort -g | head -1; }
cosim_times=$(for _ in 1 2 3; do
  s=$(date +%s.%N); ./target/release/cosim run "$work/bench.toml" >/dev/null 2>&1; e=$(date +%s.%N)
  python3 -c "print($e - $s)"
done | best)
fmpy_times=$(for _ in 1 2 3; do
  .venv/bin/python - "$stop" "$work/fmpy.csv" <<'EOF'
import sys, time
from fmpy import simulate_fmu
from fmpy.util import write_csv
stop, out = float(sys.argv[1]), sys.argv[2]
t = time.perf_counter()
result = simulate_fmu("target/fmus/musculotendon.fmu", stop_time=stop, step_size=1e-3,
                      output_interval=1e-3, fmi_type="CoSimulation")
write_csv(out, result)
print(time.perf_counter() - t)
EOF
done | best)
rows=$(($(wc -l <"$work/cosim.csv") - 1))
frows=$(($(wc -l <"$work/fmpy.csv") - 1))
python3 - "$cosim_times" "$fmpy_times" "$rows" "$frows" <<'EOF'
import sys
c, f, rows, frows = float(sys.argv[1]), float(sys.argv[2]), sys.argv[3], sys.argv[4]
print(f"cosim {c:.2f} s ({rows} rows), fmpy {f:.2f} s ({frows} rows): cosim is {f / c:.0f}x faster")
EOF
