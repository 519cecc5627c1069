#!/usr/bin/env bash
# The guard's search on the shipped follower (docs/results.md, "Lost, it
# hovers"): models/follower.safetensors behind the guard with
# configs/search.toml (search_after = 4 s, chosen on the 100 validation
# worlds before this ran: docs/results/planner/search-validation/), on the
# test episodes of test-ensemble/ (the 200 test worlds, seeds 1000..1199;
# Simple and the Hallway, 20 episodes, seeds 2000..2019), paired with the
# same file behind the guard alone (test-ensemble/*-on.csv).
set -euo pipefail
P=${1:-models/follower.safetensors}
OUT=${2:-docs/results/planner/test-search}
C="--config configs/follow.toml --config configs/actions-17.toml --config configs/guard.toml --config configs/search.toml"
skyfollow eval --policy "$P" $C --world generated --world-seeds 300000..300200 --seed 1000 \
    --per-world "$OUT/generated.csv" --json > "$OUT/generated.json"
for w in simple hallway; do
  skyfollow eval --policy "$P" $C --world $w --episodes 20 --seed 2000 \
      --per-world "$OUT/$w.csv" --json > "$OUT/$w.json"
done
python3 scripts/paired.py docs/results/planner/test-ensemble/generated-on.csv "$OUT/generated.csv" \
    --labels guard,guard+search --reference guard --by-layout > "$OUT/tables.md"
