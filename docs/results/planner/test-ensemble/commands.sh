#!/usr/bin/env bash
# The ensemble's paired test (docs/results.md, "An ensemble of students"):
# the mean Q-values of five students (`--policy a+b+...`), with and without
# the guard, on the same test episodes as test-guard/ (the 200 test worlds,
# Simple and the Hallway). The members were fixed on the 100 validation
# worlds before this ran: every student of the guard recipe (seeds 7..10)
# and follower-hg-wb4, each its run's best.safetensors.
set -euo pipefail
R=${RUNS:-runs}
B=best.safetensors
E=$R/follower-hg-guard/$B+$R/follower-hg-guard-s8/$B+$R/follower-hg-guard-s9/$B+$R/follower-hg-guard-s10/$B+$R/follower-hg-wb4/$B
OUT=docs/results/planner/test-ensemble
bash docs/results/planner/test-guard/commands.sh "$E" "$OUT"
# Against the single students behind the guard, on the same episodes.
python3 scripts/paired.py docs/results/planner/{test-guard-trained-s8,test-guard,test-ensemble}/generated-on.csv \
    --labels seed8+guard,wb4+guard,ensemble+guard --reference seed8+guard --by-layout > "$OUT/vs-single.md"
