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
# Students of the guarded recipe taught on the human figure, seed 7
# (docs/results/planner/runs/follower-hg-full{,noise}-s7/; 240k steps):
C="--config configs/follow.toml --config configs/actions-17.toml --config configs/planner.toml --config configs/guard.toml"
skyfollow train $C --set planner.w_blind=4.0 --set 'sim.figure="full"' --seed 7 --steps 240000 --run-dir runs/follower-hg-full-s7
skyfollow train $C --set planner.w_blind=4.0 --set 'sim.figure="full"' \
    --set 'detector.ground_truth.noise_profile="ssdlite"' --seed 7 --steps 240000 --run-dir runs/follower-hg-fullnoise-s7
for r in full fullnoise; do
  E="--config configs/guard.toml --world generated --world-seeds 100000..100010 --seed 1000 --set sim.figure=\"full\""
  skyfollow eval --policy runs/follower-hg-$r-s7/best.safetensors $E --json \
      --per-world $OUT/student-$r-ground-truth.csv > $OUT/student-$r-ground-truth.json
  skyfollow eval --policy runs/follower-hg-$r-s7/best.safetensors $E --detector ssdlite --json \
      --per-world $OUT/student-$r-ssdlite.csv > $OUT/student-$r-ssdlite.json
done
# The guard's search (configs/search.toml) on the same 10 worlds, the human
# figure, ground truth and SSDLite on onnxruntime (--features onnxruntime,
# scripts/ssdlite-onnx.sh, ORT_DYLIB_PATH; 80 s on one core for SSDLite's):
C="--config configs/guard.toml --config configs/search.toml --world generated --world-seeds 100000..100010 --seed 1000 --set sim.figure=\"full\""
skyfollow eval --policy models/follower.safetensors $C --json \
    --per-world $OUT/search-ground-truth-full.csv > $OUT/search-ground-truth-full.json
skyfollow eval --policy models/follower.safetensors $C --detector ssdlite --set 'detector.ssdlite.engine="onnxruntime"' --json \
    --per-world $OUT/search-ssdlite-full.csv > $OUT/search-ssdlite-full.json
