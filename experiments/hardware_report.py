"""Summary and plots of runs through the hardware path.

For each run X given (the results file X.csv of an experiment with a hardware
instance, e.g. results/rh_emulator.csv), reads what the master wrote beside it:
X.telemetry.csv (per step: wall time, lateness, step wall time, each instance's
doStep time) and X.<instance>.recording.csv (everything the hardware adapter
received: its outputs after every step, with wall timestamps), and, if a replay was
run, X.replay.csv, and X-summary.json (cosim run --summary-json) for the run's
real-time verdict. Writes a table of round trip, lateness, step and doStep time
percentiles (p50, p99, p99.9, max), the longest step after the warm-up, the link's
counters (on time, lost, late, refused), the verdict and whether the replay
reproduced the live run byte for byte, and a figure of round trip and lateness over
the run.

    python experiments/hardware_report.py results/rh_emulator.csv results/swim_emulator.csv --out results/hardware
"""
import argparse
import filecmp
import glob
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cosim_results import read_table  # noqa: E402


def table(path):
    return read_table(path)


def percentiles(x):
    x = np.sort(np.asarray(x, dtype=float))
    if x.size == 0:
        return [float("nan")] * 4
    at = lambda p: x[int(round((x.size - 1) * p))]  # noqa: E731
    return [at(0.5), at(0.99), at(0.999), x[-1]]


def us(values):
    return " / ".join(f"{v * 1e6:.1f}" for v in values)


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("results", nargs="+", help="results files X.csv of live hardware runs")
    ap.add_argument("--out", required=True, help="output prefix: writes <out>-summary.md and <out>-timing.png")
    args = ap.parse_args()
    lines = [
        "# Runs through the hardware path",
        "",
        "Per run: the exchange period, the steps; the link's counters (replies on time,",
        "lost, late, and datagrams refused); round trip (on-time replies), lateness of each",
        "step's start against its deadline, the step's wall time and the adapter's doStep,",
        "each as p50 / p99 / p99.9 / max in us; the longest step after the warm-up (step 0,",
        "the handshake) in periods; the real-time verdict (steps late of all, against",
        "[realtime] max_missed); and whether the replay of the recording reproduced the",
        "live results byte for byte.",
        "",
        "| run | period ms | steps | on time / lost / late / refused | round trip us | lateness us | step wall us | adapter doStep us | longest step, periods | real time | replay |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=False)
    for results in args.results:
        results = Path(results)
        stem = results.with_suffix("")
        telemetry = table(f"{stem}.telemetry.csv")
        recordings = sorted(glob.glob(f"{stem}.*.recording.csv"))
        if not recordings:
            raise SystemExit(f"{results}: no {stem}.<instance>.recording.csv beside it (is an instance hardware = true?)")
        recording_path = recordings[0]
        instance = Path(recording_path).name[len(stem.name) + 1 : -len(".recording.csv")]
        rec = table(recording_path)
        on_time = rec["output:link.on_time"]
        fresh = np.diff(np.concatenate([[0.0], on_time])) > 0
        round_trip = rec["output:link.round_trip"][fresh]
        counts = " / ".join(
            str(int(rec[f"output:link.{c}"][-1])) for c in ("on_time", "losses", "late", "refused")
        )
        replay = Path(f"{stem}.replay.csv")
        replayed = ("identical" if filecmp.cmp(results, replay, shallow=False) else "DIFFERS") if replay.exists() else "not run"
        period = float(np.median(telemetry["h_s"])) * 1e3
        longest = float(np.max(telemetry["step_wall_s"][1:])) * 1e3 / period
        summary = Path(f"{stem}-summary.json")
        verdict = "no summary"
        if summary.exists():
            pacing = json.loads(summary.read_text()).get("pacing") or {}
            v = pacing.get("verdict")
            if v:
                verdict = f"{'kept' if v['kept'] else 'NOT kept'} ({v['late']} of {v['steps']} late, limit {100 * v['max_missed']:g} %)"
        lines.append(
            f"| {stem.name} | {period:g} | {len(telemetry['step'])} | {counts} | {us(percentiles(round_trip))} | "
            f"{us(percentiles(telemetry['lateness_s']))} | {us(percentiles(telemetry['step_wall_s']))} | "
            f"{us(percentiles(telemetry[f'dostep_{instance}_s']))} | {longest:.2f} | {verdict} | {replayed} |"
        )
        t = rec["t_s"][fresh] + rec["h_s"][fresh]
        axes[0].plot(t, round_trip * 1e6, ".", ms=2, label=stem.name)
        axes[1].plot(telemetry["t_s"], telemetry["lateness_s"] * 1e6, ".", ms=2, label=stem.name)
    axes[0].set_ylabel("round trip (us)")
    axes[0].set_yscale("log")
    axes[1].set_ylabel("lateness (us)")
    axes[1].set_yscale("symlog", linthresh=1.0)
    for ax in axes:
        ax.set_xlabel("simulation time (s)")
        ax.legend()
        ax.grid(True, alpha=0.3)
    fig.suptitle("Exchanges with the robot emulator on loopback")
    fig.tight_layout()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(f"{out}-timing.png", dpi=120)
    Path(f"{out}-summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
