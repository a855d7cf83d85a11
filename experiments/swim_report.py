"""The swim experiment's report: the sweeps of `experiments/swim.toml` (four feet x
three trials), `experiments/swim_partial.toml` (four muscle models on the natural
foot x three trials) and `experiments/swim_damped.toml` (the four feet with the
foot's rotary damping, three dampings x three trials), averaged per group, as tables
and figures, beside the published Table 2.

    cosim sweep experiments/swim.toml --out results/swim-sweep
    cosim sweep experiments/swim_partial.toml --out results/swim-partial
    cosim sweep experiments/swim_damped.toml --out results/swim-damped
    python3 experiments/swim_report.py results/swim-sweep --partial results/swim-partial \
        --damped results/swim-damped --out results/swim

writes
  <out>-summary.csv  one row per foot, then one per muscle model: mean and SD over the
                     trials of the summary over the period of active muscle force
                     (computed inside the frog FMU, see fmus/frog/README.md): muscle
                     impulse (N s), peak shortening velocity (Lo/s), net muscle work
                     (J/kg muscle), thrust impulse (mN s), peak swimming velocity
                     (m/s), distance travelled (mm), muscle-propulsive efficiency;
                     and the stop's share of the muscle work over the whole run (%,
                     -water.energy.stop_work / frog.muscle.work), and the damping's
                     (water.energy.damping_work / frog.muscle.work; damped runs only)
  <out>-summary.md   the same as Markdown tables (printed too), then Table 2: the
                     published values beside the undamped and damped feet, and the
                     arithmetic of the published speeds (the peak speed the published
                     thrust impulse can give under the published body equation)
  <out>-table2.json  Table 2 for a later report to read (its schema: table2's docstring)
  <out>-feet.png     muscle force, shortening velocity, thrust and body velocity vs
                     time, the four feet
  <out>-gains.png    the FL and FV gains and their ratio FL/FV vs time, the four feet
  <out>-partial.png  muscle force, shortening velocity, thrust and body velocity vs
                     time, the four muscle models on the natural foot
  <out>-damped.png   the same for the four feet at the middle damping swept

Curves are the trial mean after resampling every trial to a common time base, with a
band of one standard deviation. Every file is written to a temporary name and
renamed, so a reader never sees half of one.
"""

import argparse
import csv
import functools
import json
import math
import tomllib
from collections import OrderedDict
from pathlib import Path

import numpy as np

from cosim_results import group_runs, read_results, read_summary, replace_into

FEET = ["AR 0.74", "AR 1.4 (natural)", "AR 2.9", "AR 4.9"]
MODELS = ["A*FV*FL (full)", "A only", "A*FL", "A*FV"]
ASPECT_RATIOS = [0.74, 1.4, 2.9, 4.9]
FOOT_GROUP = "water.foot.preset"
MODEL_GROUP = "frog.muscle.model"
DAMPING_GROUP = "water.foot.damping"

# (column in summary.csv, heading, factor from the SI value)
METRICS = [
    ("muscle_impulse_N_s", "muscle impulse (N s)", 1.0),
    ("peak_shortening_velocity_Lo_s", "peak shortening velocity (Lo/s)", 1.0),
    ("net_work_J_kg", "net muscle work (J/kg)", 1.0),
    ("thrust_impulse_N_s", "thrust impulse (mN s)", 1e3),
    ("peak_velocity_m_s", "peak velocity (m/s)", 1.0),
    ("distance_m", "distance (mm)", 1e3),
    ("efficiency", "efficiency", 1.0),
    ("stop_share", "stop's share of the muscle work (%)", 100.0),
    ("damping_share", "damping's share of the muscle work (%)", 100.0),
]

# The published Table 2 as far as experiments/papers.toml records it ([swim]: ranges
# over the four feet, in its units); per-foot values are not in the repo, None where
# it records no value. SI units, the keys of summary.csv.
PAPERS = tomllib.loads((Path(__file__).resolve().parent / "papers.toml").read_text())["swim"]


def _published(key, factor=1.0):
    r = PAPERS.get(key)
    return None if r is None else (r[0] * factor, r[1] * factor)


PAPER = OrderedDict([
    ("muscle_impulse_N_s", _published("muscle_impulse_N_s")),
    ("peak_shortening_velocity_Lo_s", _published("peak_shortening_velocity_Lo_s")),
    ("net_work_J_kg", _published("net_work_J_kg")),
    ("thrust_impulse_N_s", _published("thrust_impulse_mN_s", 1e-3)),
    ("peak_velocity_m_s", _published("peak_speed_m_s")),
    ("distance_m", _published("distance_m")),
])
TABLE2 = [(col, head, factor) for col, head, factor in METRICS if col in PAPER]

# The published body: m (1 + Ca) dVb/dt = thrust - K Vb |Vb|, K = 0.5 rho Cd A.
PAPER_BODY = OrderedDict(PAPERS["body"])
# The frog FMU's recorded parameters that must equal it (checked from a run's results).
BODY_COLUMNS = OrderedDict(mass_kg="frog.body.mass", Ca="frog.body.Ca", Cd="frog.body.Cd",
                           frontal_area_m2="frog.body.frontal_area")


def metric_value(run, col):
    """A metric of one run from summary.csv, SI; the stop's share derived from two."""
    if col == "stop_share":
        stop, work = run.get("stop_work_J", ""), run.get("muscle_work_J", "")
        if stop == "" or work == "" or float(work) == 0.0:
            return None
        return -float(stop) / float(work)
    if col == "damping_share":
        damping, work = run.get("damping_work_J", ""), run.get("muscle_work_J", "")
        if damping == "" or work == "" or float(work) == 0.0:
            return None
        return float(damping) / float(work)
    x = run.get(col, "")
    return None if x == "" else float(x)


@functools.lru_cache(maxsize=None)
def read_run(path):
    """A run's results (read once: Table 2 and the figures both look at them)."""
    return read_results(path)[0]


def groups(sweep, group):
    return group_runs(read_summary(sweep), group)


def labeller(names, group):
    def label(value):
        i = int(float(value))
        return names[i] if 0 <= i < len(names) else f"{group}={value}"
    return label


def stats(xs):
    """(mean, SD) of the values that are not None; (nan, nan) without any."""
    xs = np.array([x for x in xs if x is not None], dtype=float)
    if not len(xs):
        return (math.nan, math.nan)
    return (xs.mean(), xs.std(ddof=1) if len(xs) > 1 else 0.0)


def ok_runs(runs):
    return [r for r in runs if r["status"] == "ok"]


def table(by, label):
    rows = []
    for value, runs in by.items():
        ok = ok_runs(runs)
        row = OrderedDict(group=label(value), trials=len(ok), failed=len(runs) - len(ok))
        for col, _, factor in METRICS:
            mean, sd = stats([metric_value(r, col) for r in ok])
            row[col] = (mean * factor, sd * factor)
        rows.append(row)
    return rows


def by_damping(summary):
    """The damped sweep's runs: {damping: {foot preset: runs}}, in order of appearance."""
    out = OrderedDict()
    for b, runs in group_runs(summary, DAMPING_GROUP).items():
        out[b] = group_runs(runs, FOOT_GROUP)
    return out


# --- Table 2 -------------------------------------------------------------------------

def run_file(sweep, run):
    return Path(sweep) / f"run-{int(run['run']):04d}.csv"


def peak_running_impulse(sweep, run):
    """The largest running thrust impulse from rest, max over the run of
    frog.body.thrust_impulse (both feet; from the run's results file, 1 ms rows)."""
    return float(np.max(read_run(run_file(sweep, run))["frog.body.thrust_impulse"]))


def body_of(sweep, run):
    """The frog FMU's body parameters as the run recorded them."""
    data = read_run(run_file(sweep, run))
    return OrderedDict((k, float(data[c][0])) for k, c in BODY_COLUMNS.items())


def effective_mass(body):
    return body["mass_kg"] * (1.0 + body["Ca"])


class Setting:
    """One setting of the foot (its damping) over the four feet: per-foot SI statistics."""

    def __init__(self, name, damping, sweep, feet):
        self.name, self.damping, self.sweep = name, damping, Path(sweep)
        self.feet = []
        for preset, runs in feet.items():
            ok = ok_runs(runs)
            cols = OrderedDict((col, stats([metric_value(r, col) for r in ok])) for col, _, _ in METRICS)
            impulses = [peak_running_impulse(sweep, r) for r in ok]
            i = int(float(preset))
            self.feet.append(OrderedDict(
                foot=FEET[i] if 0 <= i < len(FEET) else f"{FOOT_GROUP}={preset}",
                preset=i,
                aspect_ratio=ASPECT_RATIOS[i] if 0 <= i < len(ASPECT_RATIOS) else None,
                trials=len(ok),
                failed=len(runs) - len(ok),
                columns=cols,
                peak_running_thrust_impulse_N_s=stats(impulses),
                # the peak speed over the most the running impulse allows (no drag)
                velocity_over_bound=stats([metric_value(r, "peak_velocity_m_s") * effective_mass(body_of(sweep, r)) / j
                                           for r, j in zip(ok, impulses) if j > 0]),
                _runs=ok,
            ))

    def range(self, col):
        """(min, max) over the feet of the per-foot means."""
        xs = [f["columns"][col][0] for f in self.feet if not math.isnan(f["columns"][col][0])]
        return (min(xs), max(xs)) if xs else None

    def range_of(self, key):
        xs = [f[key][0] for f in self.feet if not math.isnan(f[key][0])]
        return (min(xs), max(xs)) if xs else None

    def label(self):
        return "undamped" if self.damping == 0.0 else f"damped, b = {sci(self.damping)} N m s/rad"


def sci(x):
    """2e-4, not 0.0002 or 2e-04."""
    if x == 0.0:
        return "0"
    mantissa, exponent = f"{x:.2e}".split("e")
    return f"{mantissa.rstrip('0').rstrip('.')}e{int(exponent)}"


def fmt_range(r, factor=1.0, digits=3):
    if r is None:
        return "not in the repo"
    lo, hi = (factor * x for x in r)
    a, b = f"{lo:.{digits}g}", f"{hi:.{digits}g}"
    return a if a == b else f"{a}-{b}"


def overlaps(a, b):
    return a is not None and b is not None and a[0] <= b[1] and b[0] <= a[1]


def bound_arithmetic(body):
    """The peak speed the published thrust impulse allows under the published body
    equation, and what the model's own runs say about the same bound."""
    m_eff = effective_mass(body)
    k_drag = 0.5 * body["density_kg_m3"] * body["Cd"] * body["frontal_area_m2"]
    j_lo, j_hi = PAPER["thrust_impulse_N_s"]
    v_lo, v_hi = PAPER["peak_velocity_m_s"]
    return OrderedDict(
        effective_mass_kg=m_eff,
        drag_K_kg_m=k_drag,
        paper_thrust_impulse_N_s=[j_lo, j_hi],
        paper_peak_velocity_m_s=[v_lo, v_hi],
        # Vmax <= J / (m (1 + Ca)): the drag only takes away
        peak_velocity_bound_m_s=[j_lo / m_eff, j_hi / m_eff],
        # the reported speed over the bound, worst and best case
        reported_over_bound=[v_lo / (j_hi / m_eff), v_hi / (j_lo / m_eff)],
        # the impulse the reported speeds need at the least (no drag)
        impulse_needed_N_s=[v_lo * m_eff, v_hi * m_eff],
    )


def table2(settings, body_match, body, feet):
    """Table 2 as Markdown lines and the JSON document; `feet`: how many feet push.

    The JSON (`<out>-table2.json`, schema "swim-table2/1"; every value SI, shares as
    fractions; a statistic over the trials is {"mean": x, "sd": x}, null when absent):
      schema, generated_by
      table2_columns  the keys of Table 2's columns, in order: muscle_impulse_N_s,
                      peak_shortening_velocity_Lo_s, net_work_J_kg, thrust_impulse_N_s,
                      peak_velocity_m_s, distance_m (the keys of the sweeps' summary.csv)
      columns         {key: {name, unit}} for those and efficiency, stop_share, damping_share
      paper           {source, per_foot: false, columns: {key: {min, max} or null}}:
                      the published ranges over the four feet, null where the repo has none
      body            the published body (mass_kg, Ca, density_kg_m3, Cd, frontal_area_m2)
                      and frog_fmu_matches (the runs' recorded frog.body.* equal it)
      bound           effective_mass_kg = m (1 + Ca), drag_K_kg_m, paper_thrust_impulse_N_s
                      and paper_peak_velocity_m_s ([min, max]), peak_velocity_bound_m_s
                      (J / (m (1 + Ca))), reported_over_bound, impulse_needed_N_s, feet,
                      peak_velocity_bound_if_one_foots_m_s (feet x the bound)
      settings        [{name: "undamped" | "damped", foot_damping_N_m_s_per_rad, sweep,
                        range: {key: {min, max}} over the feet's means (Table 2's columns),
                        feet: [{foot, preset, aspect_ratio, trials, failed,
                                columns: {key: statistic} (every column of `columns`),
                                peak_running_thrust_impulse_N_s: statistic (max over the run
                                  of frog.body.thrust_impulse),
                                velocity_over_bound: statistic (peak speed x m (1 + Ca) /
                                  that impulse: at most 1)}]}]
    """
    b = bound_arithmetic(body)
    b["feet"] = feet
    # the bound if the published impulse were one foot's (x the feet)
    b["peak_velocity_bound_if_one_foots_m_s"] = [feet * x for x in b["peak_velocity_bound_m_s"]]
    heads = [h for _, h, _ in TABLE2]
    lines = ["## Table 2: the published values beside the model", "",
             "The published values as the repo quotes them: ranges over the four feet (per-foot values "
             "are not in the repo). The model's: the range of the four feet's means (3 trials each), "
             "undamped (`experiments/swim.toml`)"
             + (" and with the foot's rotary damping (`experiments/swim_damped.toml`, the aquarium's "
                "`foot.damping`)." if len(settings) > 1 else "."), "",
             "| | foot.damping (N m s/rad) | " + " | ".join(heads) + " |",
             "|---|---|" + "---|" * len(TABLE2),
             "| published | | " + " | ".join(fmt_range(PAPER[c], f) for c, _, f in TABLE2) + " |"]
    for st in settings:
        lines.append(f"| {st.label()} | {sci(st.damping)} | "
                     + " | ".join(fmt_range(st.range(c), f) for c, _, f in TABLE2) + " |")
    lines += ["", "Per foot (mean ± SD of the trials):", "",
              "| foot | foot.damping (N m s/rad) | " + " | ".join(heads) + " |",
              "|---|---|" + "---|" * len(TABLE2)]
    for i in range(len(settings[0].feet)):
        for st in settings:
            if i >= len(st.feet):
                continue
            f = st.feet[i]
            lines.append(f"| {f['foot']} | {sci(st.damping)} | "
                         + " | ".join(cell(tuple(x * fac for x in f["columns"][c])) for c, _, fac in TABLE2) + " |")

    # The arithmetic.
    (j_lo, j_hi), (v_lo, v_hi) = b["paper_thrust_impulse_N_s"], b["paper_peak_velocity_m_s"]
    (bl, bh), (rl, rh) = b["peak_velocity_bound_m_s"], b["reported_over_bound"]
    (nl, nh), (fl, fh) = b["impulse_needed_N_s"], b["peak_velocity_bound_if_one_foots_m_s"]
    m, ca = body["mass_kg"], body["Ca"]
    lines += ["", "### The published speeds do not follow from the published thrust", "",
              f"The published body equation is m (1 + Ca) dVb/dt = thrust - K Vb|Vb| with m = {m:g} kg, "
              f"Ca = {ca:g} and K = 0.5 x {body['density_kg_m3']:g} x {body['Cd']:g} x {sci(body['frontal_area_m2'])} "
              f"= {b['drag_K_kg_m']:.3g} kg/m "
              + ("(the frog FMU's body, checked from the runs' recorded parameters). " if body_match else
                 "(**the frog FMU's recorded body differs from it**). ")
              + f"From rest, m (1 + Ca) Vb(t) = ∫thrust dt - ∫K Vb² dt ≤ ∫thrust dt: the drag only takes "
              f"away, so while the thrust pushes (is not negative) the peak speed is at most the thrust "
              f"impulse over m (1 + Ca) = {m:g} x {1 + ca:g} = {b['effective_mass_kg']:.4g} kg: "
              f"Vmax ≤ {sci(j_hi)} N s / {b['effective_mass_kg']:.4g} kg = **{bh:.3f} m/s** "
              f"({sci(j_lo)} N s: {bl:.3f} m/s) with no drag at all, against the {v_lo:g}-{v_hi:g} m/s "
              f"reported, {rl:.2f}-{rh:.2f} times the bound. Those speeds need a thrust impulse of at "
              f"least {1e3 * nl:.4g}-{1e3 * nh:.4g} mN s. Read as one foot's impulse ({feet} feet push), "
              f"the bound is {fl:.3f}-{fh:.3f} m/s, still below the reported speeds."]
    und = [st for st in settings if st.damping == 0.0]
    damped = [st for st in settings if st.damping != 0.0]
    ratio = [st.range_of("velocity_over_bound") for st in settings]
    lo_r = min(r[0] for r in ratio if r)
    hi_r = max(r[1] for r in ratio if r)
    lines += ["", f"In the model the bound holds: every setting's peak speed is {100 * lo_r:.1f}-{100 * hi_r:.1f} % "
              "of its own running thrust impulse's maximum over m (1 + Ca) (the rest is the drag's)."]
    if und:
        u = und[0]
        imp, thrust, spd = (u.range(c) for c in ("muscle_impulse_N_s", "thrust_impulse_N_s", "peak_velocity_m_s"))
        lines += [""]
        lines.append(
            f"Undamped (the foot's plate inertia alone, 1e-6 kg m², in quasi-steady water), muscle impulse "
            f"{fmt_range(imp)} N s against the published {fmt_range(PAPER['muscle_impulse_N_s'])}"
            f"{'' if overlaps(imp, PAPER['muscle_impulse_N_s']) else ': the muscle is under-loaded'}, "
            f"shortening at up to {fmt_range(u.range('peak_shortening_velocity_Lo_s'))} Lo/s; thrust "
            f"impulse {fmt_range(thrust, 1e3)} mN s"
            f"{', the impulse the published speeds need' if overlaps(thrust, (nl, nh)) else ''} "
            f"(published {fmt_range(PAPER['thrust_impulse_N_s'], 1e3)}), peak speed {fmt_range(spd)} m/s"
            f"{', overlapping the published speeds' if overlaps(spd, PAPER['peak_velocity_m_s']) else ''}.")
    for st in damped:
        imp, spd = st.range("muscle_impulse_N_s"), st.range("peak_velocity_m_s")
        net, run = st.range("thrust_impulse_N_s"), st.range_of("peak_running_thrust_impulse_N_s")
        lines += [""]
        lines.append(
            f"Damped at {sci(st.damping)} N m s/rad: muscle impulse {fmt_range(imp)} N s"
            f"{' (overlapping the published range)' if overlaps(imp, PAPER['muscle_impulse_N_s']) else ''}, "
            f"{fmt_range(st.range('peak_shortening_velocity_Lo_s'))} Lo/s, "
            f"{fmt_range(st.range('net_work_J_kg'))} J/kg, the damping dissipating "
            f"{fmt_range(st.range('damping_share'), 100)} % of the muscle work; peak speed "
            f"{fmt_range(spd)} m/s, net thrust impulse {fmt_range(net, 1e3)} mN s over the active period "
            f"(its running maximum {fmt_range(run, 1e3)} mN s).")
    if damped:
        loaded = [st for st in damped if overlaps(st.range("muscle_impulse_N_s"), PAPER["muscle_impulse_N_s"])]
        fastest = max(st.range("peak_velocity_m_s")[1] for st in damped)
        lines += ["", (
            (f"The damping loads the muscle towards the published muscle columns (its impulse reaches the "
             f"published range at {', '.join(sci(st.damping) for st in loaded)} N m s/rad) "
             if loaded else
             "The damping loads the muscle towards the published muscle columns (its impulse still short of "
             "the published range at the largest damping swept) ")
            + f"and slows the body: the damped peak speeds are at most {fastest:.3g} m/s, below the published "
            f"{v_lo:g}-{v_hi:g} m/s. No foot load reproduces both the muscle columns and the speeds, and "
            f"the published thrust impulse cannot give the published speeds under any load. (A net impulse "
            f"bounds the peak only while the thrust does not turn negative before it: the damped feet's "
            f"net impulse over the active period is below its running maximum because the decelerating "
            f"foot's added mass pulls the body back; the published thrust is taken as propulsive.)")]
    lines.append("")

    units = {"muscle_impulse_N_s": "N s", "peak_shortening_velocity_Lo_s": "Lo/s", "net_work_J_kg": "J/kg",
             "thrust_impulse_N_s": "N s", "peak_velocity_m_s": "m/s", "distance_m": "m", "efficiency": "1",
             "stop_share": "1", "damping_share": "1"}
    pair = lambda ms: OrderedDict(mean=None if math.isnan(ms[0]) else ms[0], sd=None if math.isnan(ms[1]) else ms[1])
    doc = OrderedDict(
        schema="swim-table2/1",
        generated_by="experiments/swim_report.py",
        table2_columns=[c for c, _, _ in TABLE2],
        columns=OrderedDict((c, OrderedDict(name=h.split(" (")[0], unit=units[c])) for c, h, _ in METRICS),
        paper=OrderedDict(
            source="the published Table 2 as far as experiments/papers.toml records it; "
                   "ranges over the four feet",
            per_foot=False,
            columns=OrderedDict((c, None if r is None else OrderedDict(min=r[0], max=r[1])) for c, r in PAPER.items()),
        ),
        body=OrderedDict(list(body.items()) + [("frog_fmu_matches", body_match)]),
        bound=OrderedDict((k, v) for k, v in b.items()),
        settings=[OrderedDict(
            name="undamped" if st.damping == 0.0 else "damped",
            foot_damping_N_m_s_per_rad=st.damping,
            sweep=str(st.sweep),
            range=OrderedDict((c, None if st.range(c) is None else OrderedDict(min=st.range(c)[0], max=st.range(c)[1]))
                              for c, _, _ in TABLE2),
            feet=[OrderedDict(
                foot=f["foot"], preset=f["preset"], aspect_ratio=f["aspect_ratio"],
                trials=f["trials"], failed=f["failed"],
                columns=OrderedDict((c, pair(v)) for c, v in f["columns"].items()),
                peak_running_thrust_impulse_N_s=pair(f["peak_running_thrust_impulse_N_s"]),
                velocity_over_bound=pair(f["velocity_over_bound"]),
            ) for f in st.feet],
        ) for st in settings],
    )
    return lines, doc


def cell(mean_sd, digits=4):
    mean, sd = mean_sd
    return "–" if math.isnan(mean) else f"{mean:.{digits}g} ± {sd:.2g}"


def write_tables(sections, out, extra=()):
    csv_path = out.with_name(out.name + "-summary.csv")
    md_path = out.with_name(out.name + "-summary.md")

    def write_csv(tmp):
        with open(tmp, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["section", "group", "trials", "failed"]
                       + [f"{h}{s}" for _, h, _ in METRICS for s in (" mean", " sd")])
            for title, rows in sections:
                for r in rows:
                    w.writerow([title, r["group"], r["trials"], r["failed"]]
                               + [f"{x:.6g}" for col, _, _ in METRICS for x in r[col]])

    replace_into(csv_path, write_csv)
    lines = []
    for title, rows in sections:
        lines += [f"### {title}", "", "| | trials | " + " | ".join(h for _, h, _ in METRICS) + " |",
                  "|---|---|" + "---|" * len(METRICS)]
        for r in rows:
            cells = [cell(r[c]) for c, _, _ in METRICS]
            lines.append(f"| {r['group']} | {r['trials']} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += extra
    text = "\n".join(lines)
    replace_into(md_path, lambda tmp: Path(tmp).write_text(text))
    print(text)
    print(f"wrote {csv_path}\nwrote {md_path}")


def mean_curves(sweep, runs, columns):
    data = [read_run(sweep / f"run-{int(r['run']):04d}.csv") for r in runs if r["status"] == "ok"]
    if not data:
        return None, {}
    t0 = max(d["time"][0] for d in data)
    t1 = min(d["time"][-1] for d in data)
    n = max(len(d["time"]) for d in data)
    t = np.linspace(t0, t1, n)
    out = {}
    for col in columns:
        ys = np.array([np.interp(t, d["time"], d[col]) for d in data])
        out[col] = (ys.mean(axis=0), ys.std(axis=0, ddof=1) if len(ys) > 1 else np.zeros(n))
    return t, out


def figure(sweep, by, label, panels, title, out, t_max=0.2):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(panels), 1, figsize=(8, 2.5 * len(panels)), sharex=True, squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, (value, runs) in enumerate(by.items()):
        t, curves = mean_curves(sweep, runs, [c for _, c, _ in panels])
        if t is None:
            continue
        keep = t <= t_max
        for ax, (ylabel, col, factor) in zip(axes[:, 0], panels):
            mean, sd = curves[col]
            colour = colours[k % len(colours)]
            ax.plot(t[keep], factor * mean[keep], color=colour, label=label(value), lw=1.3)
            ax.fill_between(t[keep], factor * (mean - sd)[keep], factor * (mean + sd)[keep],
                            color=colour, alpha=0.15, lw=0)
            ax.set_ylabel(ylabel)
    for ax in axes[:, 0]:
        ax.grid(alpha=0.3)
        ax.axhline(0.0, color="grey", lw=0.5)
    axes[0, 0].legend(fontsize=7, loc="best")
    axes[-1, 0].set_xlabel("time (s)  (activation 0.01-0.16 s)")
    fig.suptitle(title)
    fig.tight_layout()
    replace_into(out, lambda tmp: fig.savefig(tmp, dpi=110))
    plt.close(fig)
    print(f"wrote {out}")


KINEMATICS = [
    ("muscle force (N)", "frog.muscle.force", 1.0),
    ("shortening velocity (Lo/s)", "frog.muscle.shortening_velocity", 1.0),
    ("thrust (mN)", "frog.body.thrust", 1e3),
    ("body velocity (m/s)", "frog.body_velocity", 1.0),
]


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("sweep", help="the directory `cosim sweep experiments/swim.toml --out DIR` wrote")
    p.add_argument("--partial", help="the directory `cosim sweep experiments/swim_partial.toml --out DIR` wrote")
    p.add_argument("--damped", help="the directory `cosim sweep experiments/swim_damped.toml --out DIR` wrote")
    p.add_argument("--out", required=True, help="prefix of the files written, e.g. results/swim")
    args = p.parse_args()
    sweep, out = Path(args.sweep), Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    feet = groups(sweep, FOOT_GROUP)
    foot_label = labeller(FEET, FOOT_GROUP)
    sections = [("Four feet (full muscle model)", table(feet, foot_label))]
    settings = [Setting("undamped", 0.0, sweep, feet)]
    damped = by_damping(read_summary(args.damped)) if args.damped else OrderedDict()
    for b, damped_feet in damped.items():
        sections.append((f"Four feet, foot damped at {sci(float(b))} N m s/rad (foot.damping)",
                         table(damped_feet, foot_label)))
        settings.append(Setting("damped", float(b), args.damped, damped_feet))
    if args.partial:
        models = groups(Path(args.partial), MODEL_GROUP)
        model_label = labeller(MODELS, MODEL_GROUP)
        sections.append(("Partial muscle models, natural foot (AR 1.4)", table(models, model_label)))
    first = settings[0].feet[0]["_runs"][0]
    body = OrderedDict(PAPER_BODY)
    recorded = body_of(sweep, first)
    body_match = all(abs(recorded[k] - body[k]) <= 1e-12 * abs(body[k]) for k in recorded)
    nfeet = int(read_run(run_file(sweep, first))["frog.body.feet"][0])
    lines, doc = table2(settings, body_match, body, nfeet)
    write_tables(sections, out, lines)
    json_path = out.with_name(out.name + "-table2.json")
    replace_into(json_path, lambda tmp: Path(tmp).write_text(json.dumps(doc, indent=2) + "\n"))
    print(f"wrote {json_path}")
    ntrials = max(len(r) for r in feet.values())
    figure(sweep, feet, foot_label, KINEMATICS,
           f"Swim with four feet (mean ± SD of {ntrials} trials)", out.with_name(out.name + "-feet.png"))
    figure(sweep, feet, foot_label, [
        ("FL gain", "frog.muscle.fl", 1.0),
        ("FV gain", "frog.muscle.fv", 1.0),
        ("FL / FV", "frog.muscle.fl_over_fv", 1.0),
    ], "Force-length and force-velocity gains, four feet", out.with_name(out.name + "-gains.png"), t_max=0.16)
    if args.partial:
        figure(Path(args.partial), models, model_label, KINEMATICS,
               "Partial muscle models on the natural foot", out.with_name(out.name + "-partial.png"))
    if damped:
        values = sorted(damped, key=float)
        middle = values[len(values) // 2]
        figure(Path(args.damped), damped[middle], foot_label, KINEMATICS,
               f"Swim with four feet, foot damped at {sci(float(middle))} N m s/rad",
               out.with_name(out.name + "-damped.png"))


if __name__ == "__main__":
    main()
