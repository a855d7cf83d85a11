#!/usr/bin/env bash
# Whether watching the live view slows the real-time loop: swim_emulator (the
# swimming rig at 10 kHz through its adapter and the robot emulator) run
# alternately
#   plain    without --live,
#   server   with --live and no page,
#   stream   with --live and its event stream read by a client that draws nothing,
#   browser  with --live and the page open in headless Chromium (at nice 19),
# the same experiment in the same session, `rounds` times each. Prints each run's
# lateness p50/p99/p99.9 and deadlines missed, then each variant's median p99
# against plain's (docs/benchmarks.md).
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
run=(run experiments/swim_emulator.toml -q --set "stop=$stop" -o "$work/out.csv")
ok() { [ "$1" -eq 0 ] || [ "$1" -eq 4 ]; }  # 4: ran, real time not kept
for r in $(seq 1 "$rounds"); do
  code=0; $cosim "${run[@]}" --summary-json "$work/plain-$r.json" 2>/dev/null || code=$?; ok $code
  code=0; $cosim "${run[@]}" --live --summary-json "$work/server-$r.json" 2>/dev/null || code=$?; ok $code
  code=0; .venv/bin/python experiments/live_screenshot.py "$work/page.png" --no-browser --nice 19 -- \
    $cosim "${run[@]}" --live --live-wait 60 --summary-json "$work/stream-$r.json" 2>"$work/log" || code=$?
  ok $code || { cat "$work/log" >&2; exit 1; }
  code=0; .venv/bin/python experiments/live_screenshot.py "$work/page.png" --nice 19 -- \
    $cosim "${run[@]}" --live --live-wait 60 --summary-json "$work/browser-$r.json" 2>"$work/log" || code=$?
  ok $code || { cat "$work/log" >&2; exit 1; }
  grep -h "updates received" "$work/log" | sed "s/^/round $r browser: /" || true
done
.venv/bin/python - "$work" "$rounds" <<'PY'
import json, statistics, sys
work, rounds = sys.argv[1], int(sys.argv[2])
variants = ("plain", "server", "stream", "browser")
p99 = {v: [] for v in variants}
print(f"{'run':<11} {'p50 us':>9} {'p99 us':>10} {'p99.9 us':>10} {'missed':>7} {'of':>6}")
for r in range(1, rounds + 1):
    for v in variants:
        s = json.load(open(f"{work}/{v}-{r}.json"))
        p = s["pacing"]
        q = p["lateness_s"]
        p99[v].append(q["p99"])
        print(f"{v + '-' + str(r):<11} {q['p50']*1e6:9.1f} {q['p99']*1e6:10.1f} {q['p999']*1e6:10.1f} {p['missed']:7d} {s['steps']:6d}")
base = statistics.median(p99["plain"])
for v in variants:
    m = statistics.median(p99[v])
    print(f"median lateness p99 {v:<8} {m*1e6:10.1f} us  x {m / base if base else float('nan'):.2f} of plain")
PY
