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

# run_all TREE OUT: every offline experiment of the earlier commit (by name: files
# added since, such as a base other files extend, are not runs of their own), from
# TREE with TREE's master, into OUT.
run_all() {
  local tree=$1 out=$2
  local cosim=$tree/target/release/cosim
  rm -rf "$out"
  mkdir -p "$out"
  for base_file in "$base_tree"/experiments/*.toml; do
    local name f
    name=$(basename "$base_file" .toml)
    f=$tree/experiments/$name.toml
    if grep -q '^hardware *= *true' "$f"; then
      continue
    fi
    echo "  $name" >&2
    "$cosim" run "$f" -q -o "$out/$name.csv"
    if grep -q '^\[sweep[].]' "$f" || grep -q '^\[sweep[].]' "$base_file"; then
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
def deviation(a, b):
    """Largest difference of two numeric CSVs of one shape, relative to the largest
    magnitude of its column (None when they differ in shape or text)."""
    def rows(p):
        with open(p, newline="") as f:
            return list(csv.reader(f))
    ra, rb = rows(a), rows(b)
    if len(ra) != len(rb) or ra[:1] != rb[:1]:
        return None
    header = ra[0]
    skip = {k for k, h in enumerate(header) if h in ("wall_s", "message")}
    scale = [0.0] * len(header)
    for x in ra[1:]:
        for col, u in enumerate(x):
            try:
                scale[col] = max(scale[col], abs(float(u)))
            except ValueError:
                pass
    worst = (0.0, None)
    for k, (x, y) in enumerate(zip(ra[1:], rb[1:]), start=2):
        if len(x) != len(y):
            return None
        for col, (u, v) in enumerate(zip(x, y)):
            if u == v or col in skip:
                continue
            try:
                d = abs(float(u) - float(v)) / max(scale[col], 1e-300)
            except ValueError:
                return None
            if d > worst[0]:
                worst = (d, f"line {k}, column {header[col]}")
    return worst

print(f"compare: {same} of {len(files)} results files identical")
for rel in differ:
    d = deviation(base / rel, current / rel)
    what = "" if d is None else f" (largest difference {d[0]:.1e} of its column's magnitude, at {d[1]})"
    print(f"  differs: {rel}{what}")
for rel in missing:
    print(f"  missing in this checkout: {rel}")
for rel in extra:
    print(f"  new in this checkout: {rel}")
sys.exit(0 if not differ and not missing else 1)
EOF
