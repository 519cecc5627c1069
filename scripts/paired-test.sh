#!/usr/bin/env bash
# The paired test of issue 26 (docs/results.md): the student, the general
# follower, the planner, the pass-under servo and the servo on the same 200
# held-out test worlds (world seeds 300000..300200, one episode each, seeds
# 1000..1199) and on Simple and the Hallway (20 episodes, seeds 2000..2019),
# one CSV row per episode and policy, then the table with intervals:
#   scripts/paired-test.sh STUDENT.safetensors OUT_DIR
set -euo pipefail
student=${1:?usage: scripts/paired-test.sh STUDENT.safetensors OUT_DIR}
out=${2:?usage: scripts/paired-test.sh STUDENT.safetensors OUT_DIR}
mkdir -p "$out"
bin=${SKYFOLLOW:-target/release/skyfollow}
base=(--config configs/follow.toml --config configs/actions-17.toml)
# The pass-under servo as models/general.safetensors' teacher flew it.
under=("${base[@]}" --config configs/dagger.toml --config configs/general.toml)
policies="$student,models/general.safetensors,planner,servo"
for w in generated simple hallway; do
    case $w in
        generated) where=(--world generated --world-seeds 300000..300200 --seed 1000) ;;
        *) where=(--world "$w" --episodes 20 --seed 2000) ;;
    esac
    "$bin" eval --policy "$policies" "${base[@]}" "${where[@]}" --per-world "$out/test-$w.csv" >/dev/null
    "$bin" eval --policy servo "${under[@]}" "${where[@]}" --per-world "$out/under-$w.csv" >/dev/null
    # One file per world set, the pass-under servo named apart from the servo.
    sed 1d "$out/under-$w.csv" | sed 's/^servo,/servo-pass-under,/' >>"$out/test-$w.csv"
    rm "$out/under-$w.csv"
    echo "== $w"
    python3 scripts/paired.py "$out/test-$w.csv" --reference planner \
        --names "$student=student,models/general.safetensors=general" \
        $([[ $w == generated ]] && echo --by-layout)
done
