"""The probe's force-depth curves (experiments/probe.toml): what the robot measures
against the substrate's loading curve.

    python3 experiments/probe_report.py results/probe-rubber.csv [results/probe-foam.csv ...] \
        --out results/probe

For each run: the depth of the foot's flat edge from the robot's own pose (its tip
height and pitch from its encoders, `robot.measured.*`: the edge's lowest line at mid-length, `-(z + (r + L/2) cos(pitch) -
r)` below the surface at z = 0), the force from its wrist sensor (filtered, interface
frame), depth 0 where that force first exceeds 0.1 N (fmus/substrate/README.md). The reference is
the substrate's rate-free loading curve along the same press (its `static_fz` against
its own depth, shifted to the same 0.1 N origin), i.e. the table. Writes
<out>-curves.png and <out>-summary.md (largest deviation per substrate, in N and
relative to the table's largest force), each through a temporary name.
"""

import argparse
import os
from pathlib import Path

import numpy as np

from cosim_results import read_results

NAMES = ["rubber", "cardboard", "foam", "turf", "sponge"]
TOUCH = 0.1  # N


def read(path):
    return read_results(path)[0]


def curve(d):
    r, length = d["ground.foot_radius"][0], d["ground.foot_length"][0]
    depth = -(d["robot.measured.z"] + (r + length / 2) * np.cos(d["robot.measured.pitch"]) - r)
    force = d["robot.wrench.fz"]
    first = int(np.argmax(force > TOUCH))
    if force[first] <= TOUCH:
        raise SystemExit("the measured force never exceeds 0.1 N: the foot did not reach the substrate")
    measured = (depth[first:] - depth[first], force[first:])
    # The reference: the substrate's own law, origin where it first carries 0.1 N.
    ref_depth, ref_force = d["ground.contact.depth"], d["ground.contact.static_fz"]
    k = int(np.argmax(ref_force > TOUCH))
    # Interpolate the 0.1 N crossing of the reference between samples.
    d0 = np.interp(TOUCH, ref_force[max(k - 1, 0):k + 1], ref_depth[max(k - 1, 0):k + 1])
    order = np.argsort(ref_depth[k:])
    reference = (ref_depth[k:][order] - d0, ref_force[k:][order])
    return measured, reference


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+")
    p.add_argument("--out", required=True)
    args = p.parse_args()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(args.runs), figsize=(3.4 * len(args.runs), 3.4), squeeze=False)
    lines = ["| substrate | depth range (mm) | largest force (N) | largest deviation (N) | relative |", "|---|---|---|---|---|"]
    for ax, run in zip(axes[0], args.runs):
        d = read(run)
        name = NAMES[int(d["ground.preset"][0])] if "ground.preset" in d else Path(run).stem
        (md, mf), (rd, rf) = curve(d)
        expected = np.interp(md, rd, rf)
        inside = md <= rd.max()
        dev = np.abs(mf - expected)[inside]
        lines.append(f"| {name} | 0-{md[inside].max() * 1e3:.2f} | {mf.max():.2f} | {dev.max():.3f} | {dev.max() / rf.max():.2%} |")
        ax.plot(rd * 1e3, rf, "k-", lw=2.5, alpha=0.35, label="substrate's loading curve")
        ax.plot(md * 1e3, mf, "-", lw=1.0, label="robot: sensor vs its foot's depth")
        ax.set_title(name)
        ax.set_xlabel("depth (mm, 0 at 0.1 N)")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("force (N)")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Probe at 0.5 mm/s: force-depth curves measured by the robot")
    fig.tight_layout()
    png = out.with_name(out.name + "-curves.png")
    tmp = png.with_name(png.stem + ".partial.png")
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, png)
    text = "\n".join(lines) + "\n"
    md_path = out.with_name(out.name + "-summary.md")
    tmp = md_path.with_name(md_path.name + ".partial")
    tmp.write_text(text)
    os.replace(tmp, md_path)
    print(text)
    print(f"wrote {png}\nwrote {md_path}")


if __name__ == "__main__":
    main()
