#!/usr/bin/env bash
# SSDLite's third look (docs/detectors.md, "A third look, at the image
# shrunk"): needs `--features ssdlite` and `skyfollow models fetch ssdlite`.
# Variants chosen on worlds 310000..310050 (selection/), then the defaults
# measured once on the test worlds and Simple and the Hallway (seeds from
# 1000), and on frames looking away from the person. One core each. The
# defaults are 2026-12-24's (t0.3.json); THREE is the third look.
set -euo pipefail
OUT=docs/results/detect/shrink
THREE="--set detector.ssdlite.shrink=1.5 --set detector.ssdlite.zoom_centre=[0.5,0.6]"
G="--detector ssdlite --world generated --frames 1250 --json"
sel() { skyfollow bench detect $G --world-seeds 310000..310050 "${@:2}" > $OUT/selection/$1.json; }
sel t0.3
sel t0.2 --set detector.ssdlite.score_threshold=0.2
sel z2.0-c0.6 --set 'detector.ssdlite.zoom_centre=[0.5,0.6]'
sel z2.0-c0.65 --set 'detector.ssdlite.zoom_centre=[0.5,0.65]'
sel z1.5-c0.667 --set detector.ssdlite.zoom=1.5 --set 'detector.ssdlite.zoom_centre=[0.5,0.667]'
sel t0.2-c0.6 --set detector.ssdlite.score_threshold=0.2 --set 'detector.ssdlite.zoom_centre=[0.5,0.6]'
# The rows with the shrunk look below ran before `drop_parts` (commit
# 1f262a9), but for the last:
sel z1.0-s1.5 --set detector.ssdlite.zoom=1.0 --set detector.ssdlite.shrink=1.5
sel z2.0-s2.0 --set detector.ssdlite.shrink=2.0
sel z2.0-s1.5 --set detector.ssdlite.shrink=1.5
sel z2.0-c0.6-s1.5 $THREE
sel three-looks $THREE
skyfollow bench detect $G $THREE --world-seeds 300000..300050 > $OUT/detect-generated.json
for w in simple hallway; do
  skyfollow bench detect --detector ssdlite $THREE --world $w --frames 200 --json > $OUT/detect-$w.json
  skyfollow bench detect --detector ssdlite $THREE --world $w --placed --cell-frames 1 --empty-frames 200 --json \
      > $OUT/looking-away-$w.json
done
skyfollow bench detect --detector ssdlite $THREE --world generated --placed --cell-frames 1 --empty-frames 200 --json \
    > $OUT/looking-away-generated.json
# The followers in the loop (the human figure; seeds 1000-1007, and the first
# 10 validation worlds behind the guard for the general follower):
skyfollow eval --policy models/simple.safetensors --world simple --detector ssdlite $THREE --episodes 8 --json \
    --set 'sim.figure="full"' --per-world $OUT/eval-simple-ssdlite.csv > $OUT/eval-simple-ssdlite.json
skyfollow eval --policy models/hallway.safetensors --world hallway --detector ssdlite $THREE --episodes 8 --json \
    --set 'sim.figure="full"' --per-world $OUT/eval-hallway-ssdlite.csv > $OUT/eval-hallway-ssdlite.json
skyfollow eval --policy models/follower.safetensors --config configs/guard.toml --world generated \
    --world-seeds 100000..100010 --seed 1000 --set 'sim.figure="full"' --detector ssdlite $THREE --json \
    --per-world $OUT/follower-ssdlite.csv > $OUT/follower-ssdlite.json
