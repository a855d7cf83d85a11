"""Reverse haptics in simulation against the ideal robot: the jump sweeps of several
set-ups side by side, per substrate, so a user sees what the robot's dynamics, the
force sensor's filter and the exchange rate change.

    python3 experiments/rh_report.py --out results/rh \
        ideal=results/jump-sweep 1ms=results/rh_1ms-sweep \
        50us=results/rh_50us-sweep slowdown20=results/rh_slowdown20-sweep

The first set-up is the reference. Writes
  <out>-comparison.md / .csv  per substrate and set-up: how many runs took off, trial
                              means (± SD) over those of the jump metrics (the jump from
                              the last take-off and from the first, the number of
                              take-offs, the net work of the force the jumper felt), the
                              change of the jump height and the peak ground force against
                              the reference, and the robot's peak and RMS tracking error
                              during contact and its motor saturation (set-ups with a robot)
  <out>-com.png               centre-of-mass height and the force the jumper feels vs time,
                              one column per substrate, one line per set-up
Every file is written to a temporary name and renamed.
"""

import argparse
import csv
from pathlib import Path

import numpy as np

from jump_report import groups, label, mean_curves, replace_into

COLUMNS = [
    ("jump_height_m", "jump height (m)", 1.0),
    ("first_jump_height_m", "from the first take-off (m)", 1.0),
    ("takeoffs", "take-offs", 1.0),
    ("contact_work_J", "work of the felt force on the jumper (J)", 1.0),
    ("peak_ground_force_N", "peak force (N)", 1.0),
    ("takeoff_time_s", "take-off (s)", 1.0),
    ("takeoff_velocity_m_s", "take-off velocity (m/s)", 1.0),
    ("work_total_J", "muscle work (J)", 1.0),
    ("peak_tracking_error_m", "peak tracking error (mm)", 1e3),
    ("rms_tracking_error_m", "RMS tracking error (mm)", 1e3),
    ("peak_angle_error_rad", "peak angle error (deg)", 180 / np.pi),
    ("motor_saturation_ticks", "control ticks with a motor at its limit", 1.0),
]


def jumped(r):
    # A run without a take-off reports zeros for the jump metrics: not a jump.
    return r["status"] == "ok" and float(r.get("takeoffs", "1") or 0) >= 1


def stats(runs, key):
    xs = np.array([float(r[key]) for r in runs if jumped(r) and r.get(key, "") != ""])
    if len(xs) == 0:
        return None
    return xs.mean(), (xs.std(ddof=1) if len(xs) > 1 else 0.0)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("setups", nargs="+", help="label=sweep directory; the first is the reference")
    p.add_argument("--out", required=True)
    args = p.parse_args()
    setups = []
    for s in args.setups:
        name, _, path = s.partition("=")
        if not path:
            raise SystemExit(f"{s}: expected label=directory")
        setups.append((name, Path(path), groups(Path(path))[1]))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    ref_name, _, ref = setups[0]

    header = ["substrate", "setup", "runs that jumped"] + [c[1] for c in COLUMNS] + ["height vs " + ref_name, "peak force vs " + ref_name]
    rows = []
    for value in ref:
        for name, _, by in setups:
            runs = by.get(value, [])
            row = [label(value), name, f"{sum(jumped(r) for r in runs)} of {len(runs)}"]
            for key, _, scale in COLUMNS:
                s = stats(runs, key)
                row.append("" if s is None else f"{s[0] * scale:.4g} ± {s[1] * scale:.2g}")
            for key in ("jump_height_m", "peak_ground_force_N"):
                a, b = stats(runs, key), stats(ref[value], key)
                row.append("" if a is None or b is None else f"{100 * (a[0] / b[0] - 1):+.1f} %")
            rows.append(row)

    def write_csv(tmp):
        with open(tmp, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(header)
            w.writerows(rows)

    replace_into(out.with_name(out.name + "-comparison.csv"), write_csv)
    md = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    md += ["| " + " | ".join(r) + " |" for r in rows]
    text = "\n".join(md) + "\n"
    replace_into(out.with_name(out.name + "-comparison.md"), lambda tmp: Path(tmp).write_text(text))
    print(text)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    subs = list(ref.keys())
    fig, axes = plt.subplots(2, len(subs), figsize=(3.2 * len(subs), 6), sharex=True, squeeze=False)
    for k, value in enumerate(subs):
        for name, path, by in setups:
            t, c = mean_curves(path, by.get(value, []), ["jumper.com.z", "jumper.tip.fz"])
            if t is None:
                continue
            axes[0, k].plot(t, c["jumper.com.z"][0], label=name, lw=1.2)
            axes[1, k].plot(t, c["jumper.tip.fz"][0], label=name, lw=1.0)
        axes[0, k].set_title(label(value))
        axes[1, k].set_xlabel("time (s)")
        for ax in axes[:, k]:
            ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("centre of mass z (m)")
    axes[1, 0].set_ylabel("force the jumper feels Fz (N)")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Reverse haptics in simulation vs " + ref_name + " (trial means)")
    fig.tight_layout()
    png = out.with_name(out.name + "-com.png")
    replace_into(png, lambda tmp: fig.savefig(tmp, dpi=110))
    print(f"wrote {png}")


if __name__ == "__main__":
    main()
