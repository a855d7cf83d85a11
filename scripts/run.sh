#!/usr/bin/env bash
# The main job. The reverse-haptics experiment on the robot emulator needs the
# manipulator and the hardware adapter, which do not exist yet. Until then it
# packages every FMU and, with the cosim master:
#  1. runs the jump protocol with the jumper on a virtual rubber substrate
#     (experiments/jump.toml, its summary printed) and its sweep over the five
#     substrates x 5 trials, with the per-substrate summary table and plots of the
#     centre of mass, muscle work, energies and the substrate's energy;
#  2. runs the EMG-driven musculotendon FMU over a gait-like stride
#     (experiments/musculotendon_gait.toml) and its sweep;
# writing results, run summaries and plots under results/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo build -q --release -p cosim
cargo run -q --release -p fmu-package
cosim=./target/release/cosim

$cosim run experiments/jump.toml
.venv/bin/python experiments/plot_results.py results/jump.csv \
  --out results/jump.png --title "Jump on rubber (jumper + substrate FMUs)"
$cosim sweep experiments/jump.toml --out results/jump-sweep
# Per-substrate means of the 5 trials (table) and the four figures.
.venv/bin/python experiments/jump_report.py results/jump-sweep --out results/jump

$cosim run experiments/musculotendon_gait.toml
.venv/bin/python experiments/plot_results.py results/musculotendon_gait_cosim.csv \
  --out results/musculotendon_gait.png --title "EMG-driven lower-leg muscle forces over one stride"
$cosim sweep experiments/musculotendon_gait.toml --out results/musculotendon_gait-sweep
cat results/musculotendon_gait-sweep/summary.csv
