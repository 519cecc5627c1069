#!/usr/bin/env bash
# The planner's gate on the 100 validation worlds with smaller action
# tables (docs/results.md, "Can the teacher do without the blind dash?"),
# run 2026-12-24 on the AMD EPYC, one core. Writes a16.csv / a11.csv here.
set -euo pipefail
cd "$(dirname "$0")/../../../.."
bin=${SKYFOLLOW_BIN:-target/release/skyfollow}
C="--config configs/follow.toml --config configs/actions-17.toml --config configs/planner.toml"
# 16: the 17-action table without backwards fast (forward = -2 m/s).
a16='[{forward=1,vertical=0,yaw_rate_deg=0},{forward=2,vertical=0,yaw_rate_deg=0},{forward=1,vertical=0,yaw_rate_deg=-30},{forward=1,vertical=0,yaw_rate_deg=30},{forward=0.25,vertical=0,yaw_rate_deg=-60},{forward=0.25,vertical=0,yaw_rate_deg=60},{forward=1,vertical=-0.5,yaw_rate_deg=0},{forward=1,vertical=0.5,yaw_rate_deg=0},{forward=-1,vertical=0,yaw_rate_deg=0},{forward=-1,vertical=0,yaw_rate_deg=-30},{forward=-1,vertical=0,yaw_rate_deg=30},{forward=-1,vertical=-0.5,yaw_rate_deg=0},{forward=-1,vertical=0.5,yaw_rate_deg=0},{forward=0,vertical=0,yaw_rate_deg=0},{forward=0,vertical=-0.5,yaw_rate_deg=0},{forward=0,vertical=0.5,yaw_rate_deg=0},]'
# 11: the article's 8 plus hover, climb and descend in place (no backward).
a11='[{forward=1,vertical=0,yaw_rate_deg=0},{forward=2,vertical=0,yaw_rate_deg=0},{forward=1,vertical=0,yaw_rate_deg=-30},{forward=1,vertical=0,yaw_rate_deg=30},{forward=0.25,vertical=0,yaw_rate_deg=-60},{forward=0.25,vertical=0,yaw_rate_deg=60},{forward=1,vertical=-0.5,yaw_rate_deg=0},{forward=1,vertical=0.5,yaw_rate_deg=0},{forward=0,vertical=0,yaw_rate_deg=0},{forward=0,vertical=-0.5,yaw_rate_deg=0},{forward=0,vertical=0.5,yaw_rate_deg=0},]'
out=docs/results/planner/gates
$bin eval --policy planner $C --set "task.actions=$a16" --world generated \
    --world-seeds 100000..100100 --seed 1000 --per-world $out/a16.csv
$bin eval --policy planner $C --set "task.actions=$a11" --world generated \
    --world-seeds 100000..100100 --seed 1000 --per-world $out/a11.csv
# The 17 actions with a larger cost of flying outside the camera's view
# (the recipe's teacher has w_blind = 2); Simple and the Hallway for 3.
for w in 3 4; do
    $bin eval --policy planner $C --set planner.w_blind=$w --world generated \
        --world-seeds 100000..100100 --seed 1000 --per-world $out/wblind$w.csv
done
for world in simple hallway; do
    $bin eval --policy planner $C --set planner.w_blind=3.0 --world $world \
        --seed 1000 --episodes 20 --per-world $out/wblind3-$world.csv
done
