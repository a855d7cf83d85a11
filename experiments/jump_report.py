"""The jump experiment's report: the sweep of `experiments/jump.toml` (substrates x
trials) averaged per substrate, as a table and four figures.

    cosim sweep experiments/jump.toml --out results/jump-sweep
    python3 experiments/jump_report.py results/jump-sweep --out results/jump

writes
  <out>-summary.csv   one row per substrate: mean and standard deviation over its trials
                      that took off (a run that failed or never took off is counted in
                      `failed`, not averaged)
                      of every metric in the sweep's summary.csv (peak ground force in N
                      and body weights, take-off time and velocity, jump height, muscle
                      work per muscle and total at take-off)
  <out>-summary.md    the same as a Markdown table (printed too)
  <out>-com.png       centre-of-mass height (and ground force) vs time, every substrate
  <out>-work.png      cumulative work of each muscle
  <out>-energy.png    kinetic, potential and total energy of the jumper
  <out>-substrate.png energy absorbed and returned by the substrate: the jumper's energy
                      minus the muscle work, and the work the ground force did on the foot

Curves are the trial mean after resampling every trial to a common time base (the
sweep's runs share the step, so resampling is exact here, but the report does not rely
on it), with a band of one standard deviation. Every file is written to a temporary
name and renamed, so a reader never sees half of one.
"""

import argparse
import csv
import math
from collections import OrderedDict
from pathlib import Path

import numpy as np

from cosim_results import group_runs, read_results, read_summary, replace_into

SUBSTRATES = ["rubber", "cardboard", "foam", "turf", "sponge"]
GROUP = "ground.preset"


def read_run(path):
    return read_results(path)[0]


def groups(sweep):
    summary = read_summary(sweep)
    return summary, group_runs(summary, GROUP)


def label(value):
    i = int(float(value))
    return SUBSTRATES[i] if 0 <= i < len(SUBSTRATES) else f"{GROUP}={value}"


def metric_columns(summary):
    skip = {"run", "replicate", "status", "wall_s", "message"}
    return [k for k in summary[0].keys() if k not in skip and "." not in k]


def table(by, metrics):
    rows = []
    for value, runs in by.items():
        # A run without a take-off reports zeros for the jump metrics: counted, not averaged.
        ok = [r for r in runs if r["status"] == "ok" and float(r.get("takeoffs", "1") or 0) >= 1]
        row = OrderedDict(substrate=label(value), trials=len(ok), failed=len(runs) - len(ok))
        for m in metrics:
            xs = np.array([float(r[m]) for r in ok if r[m] != ""])
            row[m] = (xs.mean(), xs.std(ddof=1) if len(xs) > 1 else 0.0) if len(xs) else (math.nan, math.nan)
        rows.append(row)
    return rows


def write_tables(rows, metrics, out):
    csv_path = out.with_name(out.name + "-summary.csv")
    md_path = out.with_name(out.name + "-summary.md")

    def write_csv(tmp):
        with open(tmp, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["substrate", "trials", "failed"] + [f"{m}{s}" for m in metrics for s in ("_mean", "_sd")])
            for r in rows:
                w.writerow([r["substrate"], r["trials"], r["failed"]] + [f"{x:.6g}" for m in metrics for x in r[m]])

    replace_into(csv_path, write_csv)
    lines = ["| substrate | trials that jumped | " + " | ".join(metrics) + " |", "|---|---|" + "---|" * len(metrics)]
    for r in rows:
        cells = [f"{r[m][0]:.4g} ± {r[m][1]:.2g}" for m in metrics]
        jumped = f"{r['trials']} of {r['trials'] + r['failed']}"
        lines.append(f"| {r['substrate']} | {jumped} | " + " | ".join(cells) + " |")
    text = "\n".join(lines) + "\n"
    replace_into(md_path, lambda tmp: Path(tmp).write_text(text))
    print(text)
    print(f"wrote {csv_path}\nwrote {md_path}")


def mean_curves(sweep, runs, columns):
    """Trial mean and SD of each column (a column may be a sum a+b or a difference a-b
    of recorded variables) on a common time base."""
    data = [read_run(sweep / f"run-{int(r['run']):04d}.csv") for r in runs if r["status"] == "ok"]
    if not data:
        return None, {}
    t0 = max(d["time"][0] for d in data)
    t1 = min(d["time"][-1] for d in data)
    n = max(len(d["time"]) for d in data)
    t = np.linspace(t0, t1, n)
    out = {}
    for col in columns:
        ys = []
        for d in data:
            y = np.zeros_like(d["time"])
            for sign, name in terms(col):
                y = y + sign * d[name]
            ys.append(np.interp(t, d["time"], y))
        ys = np.array(ys)
        out[col] = (ys.mean(axis=0), ys.std(axis=0, ddof=1) if len(ys) > 1 else np.zeros(n))
    return t, out


def terms(col):
    out, sign, name = [], 1.0, ""
    for c in col:
        if c in "+-" and name:
            out.append((sign, name))
            sign, name = (1.0 if c == "+" else -1.0), ""
        else:
            name += c
    out.append((sign, name))
    return out


def figure(sweep, by, panels, title, out):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(panels), 1, figsize=(8, 2.8 * len(panels)), sharex=True, squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, (value, runs) in enumerate(by.items()):
        t, curves = mean_curves(sweep, runs, [c for _, cols in panels for c, _ in cols])
        if t is None:
            continue
        for ax, (ylabel, cols) in zip(axes[:, 0], panels):
            for j, (col, style) in enumerate(cols):
                mean, sd = curves[col]
                name = label(value) if j == 0 else None
                ax.plot(t, mean, style, color=colours[k % len(colours)], label=name, lw=1.3)
                ax.fill_between(t, mean - sd, mean + sd, color=colours[k % len(colours)], alpha=0.15, lw=0)
            ax.set_ylabel(ylabel)
    for ax, (ylabel, cols) in zip(axes[:, 0], panels):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
        ax.axvline(0.05, color="grey", lw=0.6, ls=":")
    axes[-1, 0].set_xlabel("time (s)  (muscles on at 0.05 s, dotted)")
    fig.suptitle(title)
    fig.tight_layout()
    replace_into(out, lambda tmp: fig.savefig(tmp, dpi=110))
    plt.close(fig)
    print(f"wrote {out}")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("sweep", help="the directory `cosim sweep experiments/jump.toml --out DIR` wrote")
    p.add_argument("--out", required=True, help="prefix of the files written, e.g. results/jump")
    args = p.parse_args()
    sweep, out = Path(args.sweep), Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    summary, by = groups(sweep)
    metrics = metric_columns(summary)
    write_tables(table(by, metrics), metrics, out)
    ntrials = max(len(r) for r in by.values())
    figure(sweep, by, [
        ("centre of mass z (m)", [("jumper.com.z", "-")]),
        ("ballistic apex (m)", [("jumper.com.ballistic_apex", "-")]),
        ("ground force Fz (N)", [("ground.contact.fz", "-")]),
    ], f"Jump on five substrates: centre of mass (mean ± SD of {ntrials} trials)", out.with_name(out.name + "-com.png"))
    figure(sweep, by, [
        ("hip extensor work (J)", [("jumper.hip_extensor.work", "-")]),
        ("knee extensor work (J)", [("jumper.knee_extensor.work", "-")]),
        ("ankle extensor work (J)", [("jumper.ankle_extensor.work", "-")]),
        ("total muscle work (J)", [("jumper.muscle_work", "-")]),
    ], "Cumulative muscle work", out.with_name(out.name + "-work.png"))
    figure(sweep, by, [
        ("kinetic (J)", [("jumper.energy.kinetic", "-")]),
        ("potential (J)", [("jumper.energy.potential", "-")]),
        ("total (J)", [("jumper.energy.kinetic+jumper.energy.potential", "-")]),
    ], "Mechanical energy of the jumper (potential 0 at the start)", out.with_name(out.name + "-energy.png"))
    figure(sweep, by, [
        ("energy - muscle work (J)",
         [("jumper.energy.kinetic+jumper.energy.potential-jumper.muscle_work", "-"),
          ("jumper.energy.contact_work", "--")]),
        ("held by the substrate (J)", [("ground.contact.elastic_energy", "-")]),
        ("dissipated by the substrate (J)", [("ground.contact.dissipated_energy", "-")]),
    ], "Energy absorbed and returned by the substrate\n"
       "solid: jumper energy - muscle work; dashed: work of the ground force on the foot\n"
       "(the difference is the joint limits' share)", out.with_name(out.name + "-substrate.png"))


if __name__ == "__main__":
    main()
