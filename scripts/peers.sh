#!/usr/bin/env bash
# The heavy peers, kept out of CI: installs PyTorch, Stable-Baselines3 (and,
# with PEERS_RAY=1, Ray RLlib) from PyPI into a venv, then trains on the
# same budget, 3 seeds each, side by side:
#   skyfollow train   (the Rust D3QN, configs/small.toml)
#   examples/sb3_dqn.py      (SB3 DQN, CnnPolicy)
#   examples/cleanrl_dqn.py  (single-file double + dueling DQN in torch)
# and writes one JSON line per run to $OUT/runs.jsonl (default out/peers).
# Follow rate = detected steps / task.max_steps over the 10 greedy episodes
# of seeds 1000000.. for every library.
#
# Env: PEERS_VENV (default .venv-peers), SEEDS (default "1 2 3"), STEPS
# (default 15000, small.toml's train.total_steps), THREADS (torch
# threads, default 2), OUT, SKYFOLLOW_BIN (a built `skyfollow`; default:
# cargo build --release), PEERS_WHEEL (install this wheel instead of
# building ./python).
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${PEERS_VENV:-.venv-peers}"
out="${OUT:-out/peers}"
seeds="${SEEDS:-1 2 3}"
steps="${STEPS:-15000}"
threads="${THREADS:-2}"
mkdir -p "$out"

if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install -q --upgrade pip
"$venv/bin/python" -m pip install -q "${PEERS_WHEEL:-./python}" torch stable-baselines3
if [ "${PEERS_RAY:-0}" = 1 ]; then
    "$venv/bin/python" -m pip install -q "ray[rllib]"
fi

if [ -n "${SKYFOLLOW_BIN:-}" ]; then
    bin="$SKYFOLLOW_BIN"
else
    cargo build -q --release -p skyfollow --bin skyfollow
    bin="$(cargo metadata --format-version 1 --no-deps | python3 -c 'import json,sys; print(json.load(sys.stdin)["target_directory"])')/release/skyfollow"
fi

# The small config without its periodic evaluations (the Python libraries
# evaluate only at the end, outside the timed training).
cfg="$out/small-noeval.toml"
sed 's/^eval_every = .*/eval_every = 0/' configs/small.toml > "$cfg"

runs="$out/runs.jsonl"
: > "$runs"
for seed in $seeds; do
    # skyfollow's own trainer: wall time of `train`, then its final policy
    # evaluated on the same 10 episodes as the Python libraries.
    dir="$out/skyfollow-s$seed"
    rm -rf "$dir"
    start=$(date +%s.%N)
    "$bin" train --config "$cfg" --seed "$seed" --steps "$steps" \
        --run-dir "$dir" >/dev/null 2>&1
    end=$(date +%s.%N)
    "$bin" eval --policy "$dir/final.safetensors" --config configs/small.toml \
        --episodes 10 --seed 1000000 --json > "$dir/eval.json"
    python3 - "$dir/eval.json" "$seed" "$steps" "$start" "$end" >> "$runs" <<'PY'
import json, sys
ev = json.load(open(sys.argv[1]))
ev = ev[0] if isinstance(ev, list) else ev
seed, steps, t = int(sys.argv[2]), int(sys.argv[3]), float(sys.argv[5]) - float(sys.argv[4])
print(json.dumps({"library": "skyfollow train", "seed": seed, "total_timesteps": steps,
                  "train_wall_s": round(t, 1), "env_steps_per_s": round(steps / t, 1),
                  "eval_mean_return": ev["mean_return"], "eval_mean_length": ev["mean_length"],
                  "eval_follow_rate": ev["tracking_rate"] * ev["mean_length"] / 200,
                  "eval_collision_rate": ev["collision_rate"]}))
PY
    "$venv/bin/python" examples/sb3_dqn.py --seed "$seed" --total-timesteps "$steps" --threads "$threads" >> "$runs"
    "$venv/bin/python" examples/cleanrl_dqn.py --seed "$seed" --total-timesteps "$steps" --threads "$threads" >> "$runs"
done
if [ "${PEERS_RAY:-0}" = 1 ]; then
    "$venv/bin/python" examples/rllib_dqn.py --num-env-runners 2 --iterations 5 | tee "$out/rllib.jsonl"
fi
cat "$runs"
