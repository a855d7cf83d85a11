#!/usr/bin/env bash
# Runs every offline experiment of experiments/ (each file once, its sweep when it
# has one, and the probe of every substrate as the main job runs it) with the master
# and FMUs of this checkout and with those of an earlier commit, and compares the
# results: every results CSV byte for byte, and each sweep's summary.csv without its
# wall-time column. Experiments that need hardware (a hardware = true instance) are
# left out: their results depend on the wall clock.
#
#   bash scripts/compare-results.sh BASE        # BASE: a commit, e.g. main~3
#
# The earlier commit is checked out with `git worktree` under target/compare/base
# and built there (its own target/ inside it, so this checkout's build is left
# alone); results go to target/compare/{base,current}/. KEEP_BASE_RESULTS=1 reuses
# the earlier commit's results from a previous comparison. Exit status 0 when every
# file is identical, 1 otherwise (the differences are listed).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
base_commit=${1:?usage: scripts/compare-results.sh BASE_COMMIT}
work=$root/target/compare
mkdir -p "$work"

bash scripts/setup.sh

# The earlier commit, built in its own worktree (or BASE_TREE, a checkout of it
# that is built already).
want=$(git rev-parse "$base_commit^{commit}")
base_tree=${BASE_TREE:-$work/base-tree}
if [ -z "${BASE_TREE:-}" ]; then
  if [ -d "$base_tree" ] && [ "$(git -C "$base_tree" rev-parse HEAD)" != "$want" ]; then
    git worktree remove --force "$base_tree"
  fi
  [ -d "$base_tree" ] || git worktree add --detach "$base_tree" "$want" >/dev/null
  (cd "$base_tree" && cargo build -q --release -p cosim && cargo run -q --release -p fmu-package >/dev/null)
elif [ "$(git -C "$base_tree" rev-parse HEAD)" != "$want" ]; then
  echo "compare: BASE_TREE $base_tree is not at $base_commit" >&2
  exit 2
fi
# This checkout.
cargo build -q --release -p cosim
cargo run -q --release -p fmu-package >/dev/null

# run_all TREE OUT: every offline experiment of TREE with TREE's master, into OUT.
run_all() {
  local tree=$1 out=$2
  local cosim=$tree/target/release/cosim
  rm -rf "$out"
  mkdir -p "$out"
  for f in "$tree"/experiments/*.toml; do
    local name
    name=$(basename "$f" .toml)
    if grep -q '^hardware *= *true' "$f"; then
      continue
    fi
    # Files an experiment only includes (no instances of its own) are not runs.
    if ! grep -q '^\[instances\.' "$f" && ! grep -q '^extends *=' "$f"; then
      continue
    fi
    echo "  $name" >&2
    "$cosim" run "$f" -q -o "$out/$name.csv"
    if grep -q '^\[sweep[].]' "$f"; then
      "$cosim" sweep "$f" --jobs 2 --out "$out/$name-sweep" 2>"$out/$name-sweep.log"
    fi
  done
  for p in "0 5.2 rubber" "1 16.2 cardboard" "2 6.6 foam" "3 26.2 turf" "4 62.2 sponge"; do
    set -- $p
    "$cosim" run "$tree/experiments/probe.toml" -q --set ground.preset="$1" --set stop="$2" \
      -o "$out/probe-$3.csv"
  done
}

if [ -z "${KEEP_BASE_RESULTS:-}" ] || [ ! -d "$work/base" ]; then
  echo "compare: running the experiments of $base_commit ($want)" >&2
  run_all "$base_tree" "$work/base"
fi
echo "compare: running the experiments of this checkout" >&2
run_all "$root" "$work/current"

.venv/bin/python - "$work/base" "$work/current" <<'EOF'
import csv, filecmp, pathlib, sys

base, current = map(pathlib.Path, sys.argv[1:3])
files = sorted(p.relative_to(base) for p in base.rglob("*.csv"))
differ, missing, same = [], [], 0
for rel in files:
    a, b = base / rel, current / rel
    if not b.exists():
        missing.append(rel)
        continue
    if rel.name == "summary.csv":
        # The wall time of each run is the machine's, not the experiment's.
        def rows(p):
            with open(p, newline="") as f:
                r = list(csv.reader(f))
            drop = r[0].index("wall_s") if r and "wall_s" in r[0] else None
            return [[c for k, c in enumerate(row) if k != drop] for row in r]
        equal = rows(a) == rows(b)
    else:
        equal = filecmp.cmp(a, b, shallow=False)
    if equal:
        same += 1
    else:
        differ.append(rel)
extra = sorted(p.relative_to(current) for p in current.rglob("*.csv") if not (base / p.relative_to(current)).exists())
print(f"compare: {same} of {len(files)} results files identical")
for rel in differ:
    print(f"  differs: {rel}")
for rel in missing:
    print(f"  missing in this checkout: {rel}")
for rel in extra:
    print(f"  new in this checkout: {rel}")
sys.exit(0 if not differ and not missing else 1)
EOF
