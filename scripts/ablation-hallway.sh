#!/usr/bin/env bash
# The hallway ablation of docs/results.md: 8 vs 17 actions x the article's
# reward vs the reward with the keep-distance and lost-person terms, then
# what the first cells suggested (the 8 actions plus hover/climb/descend in
# place without the backward ones; a collision penalty of -50; learning from
# the pass-under servo: demonstrations, DQfD, DAgger), 3 seeds per
# cell, the same budget per cell (configs/follow.toml: 60,000
# steps at 42x42; the four a17-teacher/dqfd/dagger cells 150,000). CELLS
# picks cells (default: the first eight). Each run trains with one worker thread, two runs at a time
# (on 2 cores that does more updates than one two-thread run), then its
# best.safetensors is evaluated on the 20 fixed episodes (seeds 1000..1019,
# 600 steps) that every table in docs/results.md uses.
#
#   scripts/ablation-hallway.sh OUT [JOBS]
#
# Resumable: a finished run (summary.json) is kept, an interrupted one
# resumed. Then `python3 scripts/ablation_table.py OUT` prints the table.
set -euo pipefail
out=${1:?usage: scripts/ablation-hallway.sh OUT [JOBS]}
jobs=${2:-2}
bin=${SKYFOLLOW_BIN:-target/release/skyfollow}
seeds=${SEEDS:-"1 2 3"}
shaped="--set task.reward.distance_weight=0.5 --set task.reward.lost_penalty=1.0"
# The article's 8 actions plus hovering, climbing or descending in place
# (the 17-action table without its backward actions).
a=(1,0,0 2,0,0 1,0,-30 1,0,30 0.25,0,-60 0.25,0,60 1,-0.5,0 1,0.5,0 0,0,0 0,-0.5,0 0,0.5,0)
hover="--set task.actions=[$(for x in "${a[@]}"; do IFS=, read -r f v y <<< "$x"; printf '{forward=%s,vertical=%s,yaw_rate_deg=%s},' "$f" "$v" "$y"; done)]"
declare -A cells=(
  [a8-article]="--config configs/follow.toml"
  [a8-shaped]="--config configs/follow.toml $shaped"
  [a17-article]="--config configs/follow.toml --config configs/actions-17.toml"
  [a17-shaped]="--config configs/follow.toml --config configs/actions-17.toml $shaped"
  [a11-shaped]="--config configs/follow.toml $hover $shaped"
  [a11-shaped-c50]="--config configs/follow.toml $hover $shaped --set task.reward.collision=-50"
  [a17-shaped-c50]="--config configs/follow.toml --config configs/actions-17.toml $shaped --set task.reward.collision=-50"
  [a17-close]="--config configs/follow.toml --config configs/actions-17.toml --set task.reward.distance_weight=1.0 --set task.reward.target_box_height=0.7 --set task.reward.lost_penalty=1.0"
  # Learning from the pass-under servo, 150,000 steps (configs/teacher.toml
  # and configs/dagger.toml set the budget): demonstrations only; DQfD's
  # margin term on the teacher's own steps; DAgger (every step labelled,
  # the teacher flies half the episodes of the whole run); labels only (the
  # agent flies every episode).
  [a17-teacher]="--config configs/follow.toml --config configs/actions-17.toml --config configs/teacher.toml"
  [a17-dqfd]="--config configs/follow.toml --config configs/actions-17.toml --config configs/teacher.toml --set agent.imitation_weight=1.0"
  [a17-dagger]="--config configs/follow.toml --config configs/actions-17.toml --config configs/dagger.toml"
  [a17-dagger-p0]="--config configs/follow.toml --config configs/actions-17.toml --config configs/dagger.toml --set train.teacher_probability=0.0"
)
run_one() {  # cell seed
  local dir="$out/$1/s$2"
  if [ ! -f "$dir/summary.json" ]; then
    if [ -f "$dir/checkpoints/latest" ]; then
      RAYON_NUM_THREADS=1 "$bin" train --resume "$dir" > "$dir.log" 2>&1
    else
      rm -rf "$dir"; mkdir -p "$(dirname "$dir")"
      # shellcheck disable=SC2086
      RAYON_NUM_THREADS=1 "$bin" train ${cells[$1]} --seed "$2" --run-dir "$dir" > "$dir.log" 2>&1
    fi
  fi
  if [ ! -f "$dir/eval-1000.json" ]; then
    "$bin" eval --policy "$dir/best.safetensors" --world hallway --episodes 20 --seed 1000 \
      --json --per-episode > "$dir/eval-1000.json.tmp" 2>/dev/null
    mv "$dir/eval-1000.json.tmp" "$dir/eval-1000.json"
  fi
  echo "$1 s$2 done: $(head -c 120 "$dir/eval-1000.json")"
}
export -f run_one
export out bin
export cells_decl; cells_decl=$(declare -p cells)
cell_list=${CELLS:-"a8-article a8-shaped a17-article a17-shaped a11-shaped a11-shaped-c50 a17-shaped-c50 a17-close"}
for s in $seeds; do for c in $cell_list; do echo "$c $s"; done; done |
  xargs -P "$jobs" -L 1 bash -c 'eval "$cells_decl"; run_one "$0" "$1"'
