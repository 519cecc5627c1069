#!/usr/bin/env bash
# models/follower.safetensors behind the guard on the first 10 validation
# worlds (100000..100010, episode seeds 1000..1009): ground truth on the
# capsule figure (the default, which its students were trained on), ground
# truth on the human figure, and SSDLite on the human figure (needs
# `--features ssdlite` and `skyfollow models fetch ssdlite`; about 20 min on
# one core). docs/detectors.md, "The follower for every world on SSDLite".
set -euo pipefail
OUT=docs/results/detect/follower-generated
C="--config configs/guard.toml --world generated --world-seeds 100000..100010 --seed 1000"
skyfollow eval --policy models/follower.safetensors $C --per-world $OUT/ground-truth-capsules.csv
skyfollow eval --policy models/follower.safetensors $C --set 'sim.figure="full"' --json \
    --per-world $OUT/ground-truth-full.csv > $OUT/ground-truth-full.json
skyfollow eval --policy models/follower.safetensors $C --set 'sim.figure="full"' --detector ssdlite --json \
    --per-world $OUT/ssdlite-full.csv > $OUT/ssdlite-full.json
