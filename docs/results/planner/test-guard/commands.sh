#!/usr/bin/env bash
# The guard's paired test (docs/results.md, "The guard"): follower-hg-wb4's
# best.safetensors (validation 0.645 / 0.38 at 210k steps) with and without
# the guard, on the 200 test worlds (one episode each, seeds 1000..1199) and
# 20 episodes of Simple and the Hallway (seeds 2000..2019). The guard's
# settings (configs/defaults.toml [guard]) were chosen on the 100
# validation worlds before this ran.
set -euo pipefail
P=${1:-runs/follower-hg-wb4/best.safetensors}
OUT=${2:-docs/results/planner/test-guard}
C="--config configs/follow.toml --config configs/actions-17.toml"
for g in off on; do
  G=""; [ $g = on ] && G="--config configs/guard.toml"
  skyfollow eval --policy "$P" $C $G --world generated --world-seeds 300000..300200 --seed 1000 \
      --per-world "$OUT/generated-$g.csv" --json > "$OUT/generated-$g.json"
  for w in simple hallway; do
    skyfollow eval --policy "$P" $C $G --world $w --episodes 20 --seed 2000 \
        --per-world "$OUT/$w-$g.csv" --json > "$OUT/$w-$g.json"
  done
done
# The paired table (tables.md): both policies' rows in one CSV.
python3 - "$OUT" <<'PY'
import csv, sys
out = sys.argv[1]
rows = []
for g, name in (("off", "student"), ("on", "student+guard")):
    for r in csv.DictReader(open(f"{out}/generated-{g}.csv")):
        r["policy"] = name
        rows.append(r)
w = csv.DictWriter(open(f"{out}/generated-both.csv", "w"), fieldnames=rows[0].keys())
w.writeheader()
w.writerows(rows)
PY
python3 scripts/paired.py "$OUT/generated-both.csv" --reference student --by-layout > "$OUT/tables.md"
