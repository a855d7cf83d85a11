#!/usr/bin/env bash
# Whether a page watching the live view slows the real-time loop: swim_emulator
# (the swimming rig at 10 kHz through its adapter and the robot emulator) run
# alternately without --live, and with --live and a page connected in headless
# Chromium (experiments/live_screenshot.py holds it open for the whole run), the
# same experiment in the same session, `rounds` times each. Prints each run's
# lateness p50/p99/p99.9, deadlines missed and the page's updates, then the
# median p99 of each variant and their ratio (docs/benchmarks.md).
#
#   bash scripts/bench-live.sh [rounds] [stop-seconds]
set -euo pipefail
cd "$(dirname "$0")/.."
rounds=${1:-3}
stop=${2:-2.0}
bash scripts/setup.sh >/dev/null
cargo build -q --release -p cosim -p robot-emulator
cargo run -q --release -p fmu-package >/dev/null
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cosim=target/release/cosim
for r in $(seq 1 "$rounds"); do
  $cosim run experiments/swim_emulator.toml -q --set "stop=$stop" -o "$work/plain.csv" \
    --summary-json "$work/plain-$r.json" || [ $? -eq 4 ]
  .venv/bin/python experiments/live_screenshot.py "$work/page.png" --at 0.5 -- \
    $cosim run experiments/swim_emulator.toml -q --set "stop=$stop" -o "$work/live.csv" \
    --live --live-wait 60 --summary-json "$work/live-$r.json" 2> "$work/live-$r.log" || [ $? -eq 4 ]
  grep -h "updates received" "$work/live-$r.log" | sed "s/^/round $r: /" || true
done
.venv/bin/python - "$work" "$rounds" <<'PY'
import json, statistics, sys
work, rounds = sys.argv[1], int(sys.argv[2])
p99 = {"plain": [], "live": []}
print(f"{'run':<10} {'p50 us':>8} {'p99 us':>8} {'p99.9 us':>9} {'missed':>7} {'steps':>7}")
for r in range(1, rounds + 1):
    for v in ("plain", "live"):
        s = json.load(open(f"{work}/{v}-{r}.json"))
        p = s["pacing"]
        q = p["lateness_s"]
        p99[v].append(q["p99"])
        print(f"{v}-{r:<4} {q['p50']*1e6:8.1f} {q['p99']*1e6:8.1f} {q['p999']*1e6:9.1f} {p['missed']:7d} {s['steps']:7d}")
a, b = statistics.median(p99["plain"]), statistics.median(p99["live"])
print(f"median lateness p99: without a page {a*1e6:.1f} us, with a page {b*1e6:.1f} us, ratio {b/a if a else float('nan'):.2f}")
PY
