"""Benchmarks of the Python package (docs/benchmarks.md, "biocosim"): every
figure against a baseline measured in the same run.

1. A sweep of 20 jump runs on a Dask LocalCluster of 2 worker processes against
   the same runs on 1 worker (the speed-up), and the Dask overhead per run
   against the same runs in the local pool (2 `cosim run` processes at once).
2. `biocosim.run` of the jump against `cosim run` of it (a process each time,
   as a user runs it), alternating, the median of each.
"""

import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from distributed import Client, LocalCluster

import biocosim
from biocosim.sweeps import read_results_csv

ROOT = Path(__file__).resolve().parents[1]
JUMP = ROOT / "experiments" / "jump.toml"
# jump.toml's first 20 trials (4 substrates x 5 start heights).
HEIGHTS = {0: 0.001382231, 1: 0.000913336, 2: 0.000915448, 3: -0.004208147}
RUNS = [{"ground.preset": p, "jumper.tip_height0": h + d}
        for p, h in HEIGHTS.items() for d in (-0.0005, -0.00025, 0.0, 0.00025, 0.0005)]
REPEATS = 3


def timed_sweep(out, client=None, jobs=None):
    t = time.perf_counter()
    summary = biocosim.sweep(JUMP, RUNS, client=client, jobs=jobs, out=out, fresh=True, progress=False)
    wall = time.perf_counter() - t
    assert (summary["status"] == "ok").all(), summary["message"].tolist()
    return wall


def main():
    tmp = Path(tempfile.mkdtemp(prefix="bench-biocosim-"))
    lines = []
    say = lambda s="": (print(s, flush=True), lines.append(s))
    say(f"# biocosim benchmarks ({time.strftime('%Y-%m-%d %H:%M:%S')}, {len(RUNS)} jump runs per sweep)")
    say()
    # Warm: the FMUs unpacked into the cache, the page cache filled.
    biocosim.run(JUMP)
    walls = {"dask 1 worker": [], "dask 2 workers": [], "local pool, 2 at once": []}
    for r in range(REPEATS):
        for n in (1, 2):
            with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                              host="127.0.0.1") as cluster, Client(cluster) as client:
                client.run(lambda: __import__("biocosim.sweeps") and None)  # imports paid before timing
                walls[f"dask {n} worker{'s' if n > 1 else ''}"].append(timed_sweep(tmp / f"d{n}-{r}", client))
        walls["local pool, 2 at once"].append(timed_sweep(tmp / f"l-{r}", jobs=2))
    best = {k: min(v) for k, v in walls.items()}
    say("| sweep of 20 jump runs | wall s (best of %d) | every repeat |" % REPEATS)
    say("| --- | --- | --- |")
    for k, v in walls.items():
        say(f"| {k} | {best[k]:.2f} | {', '.join(f'{x:.2f}' for x in v)} |")
    say()
    speedup = best["dask 1 worker"] / best["dask 2 workers"]
    pairs = [a / b for a, b in zip(walls["dask 1 worker"], walls["dask 2 workers"])]
    overhead = (best["dask 2 workers"] - best["local pool, 2 at once"]) / len(RUNS) * 2
    say(f"speed-up, 2 workers over 1: {speedup:.2f}x of the best times (aim >= 1.8x); "
        f"repeat by repeat: {', '.join(f'{x:.2f}x' for x in pairs)}")
    say(f"Dask overhead per run (2 workers against the local pool of 2, per run and slot): {overhead * 1e3:.0f} ms")
    say()

    # 2. biocosim.run against cosim run: both writing the CSV (the same work),
    # and biocosim.run to a DataFrame alone.
    cli, py_csv, py = [], [], []
    for k in range(7):
        out = tmp / "cli.csv"
        t = time.perf_counter()
        subprocess.run([biocosim.cosim_program(), "run", str(JUMP), "--output", str(out), "--quiet"], check=True)
        cli.append(time.perf_counter() - t)
        t = time.perf_counter()
        biocosim.run(JUMP, output=tmp / "py.csv")
        py_csv.append(time.perf_counter() - t)
        t = time.perf_counter()
        df = biocosim.run(JUMP)
        py.append(time.perf_counter() - t)
    ref = read_results_csv(out)
    identical = all((df[c].to_numpy() == ref[c].to_numpy()).all() for c in ref.columns)
    same_file = (tmp / "py.csv").read_bytes() == out.read_bytes()
    c, pc, p = statistics.median(cli), statistics.median(py_csv), statistics.median(py)
    say("| one jump run | median wall s (7 each, alternating) |")
    say("| --- | --- |")
    say(f"| cosim run (a process, CSV written) | {c:.3f} |")
    say(f"| biocosim.run(output=...) (in this process, the same CSV written, and a DataFrame) | {pc:.3f} |")
    say(f"| biocosim.run (in this process, a DataFrame only) | {p:.3f} |")
    say()
    say(f"biocosim.run(output=...) / cosim run: {pc / c:.3f}, biocosim.run / cosim run: {p / c:.3f} "
        f"(aim <= 1.05); DataFrame values bit-identical to the CSV: {identical}; the CSV files byte-identical: {same_file}")
    bench = ROOT / "target" / "bench"
    bench.mkdir(parents=True, exist_ok=True)
    (bench / "biocosim.txt").write_text("\n".join(lines) + "\n")
    print(f"written: {bench / 'biocosim.txt'}")


if __name__ == "__main__":
    sys.exit(main())
