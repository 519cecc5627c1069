"""Stable-Baselines3 DQN (CnnPolicy) on skyfollow's Gymnasium env.

    pip install ./python torch stable-baselines3
    python examples/sb3_dqn.py --env-id skyfollow/Hallway-v0 --total-timesteps 15000 --seed 1

The hyper-parameters follow configs/small.toml (skyfollow's small RL
run) as closely as SB3 allows: SB3's DQN is neither double nor dueling (its
CnnPolicy is the Nature CNN with one Q head), which skyfollow's D3QN is.
Prints one JSON line: training wall time, env-steps/s, and the greedy
evaluation's mean return and follow rate (detected steps / task.max_steps).
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import torch
from stable_baselines3 import DQN

import skyfollow


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env-id", default="skyfollow/Hallway-v0")
    p.add_argument("--config", default="configs/small.toml", help="run config the env is built from")
    p.add_argument("--total-timesteps", type=int, default=15_000, help="train.total_steps")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--eval-episodes", type=int, default=10, help="train.eval_episodes")
    p.add_argument("--eval-seed", type=int, default=1_000_000, help="train.eval_seed")
    p.add_argument("--threads", type=int, default=0, help="torch.set_num_threads (0: default)")
    a = p.parse_args()
    if a.threads:
        torch.set_num_threads(a.threads)
    env = gym.make(a.env_id, config=a.config)
    model = DQN(
        "CnnPolicy", env, seed=a.seed, verbose=0,
        learning_rate=2.5e-4,          # agent.learning_rate
        buffer_size=20_000,            # agent.buffer_size
        learning_starts=1000,          # agent.learning_starts
        batch_size=32,                 # agent.batch_size
        gamma=0.99,                    # agent.gamma
        train_freq=4,                  # agent.train_frequency
        gradient_steps=1,
        target_update_interval=500,    # agent.target_update.every (hard copies)
        exploration_fraction=0.4,      # agent.exploration.epsilon_fraction
        exploration_initial_eps=1.0,   # epsilon_start
        exploration_final_eps=0.05,    # epsilon_end
        max_grad_norm=10.0,            # agent.max_grad_norm
    )
    start = time.time()
    model.learn(total_timesteps=a.total_timesteps)
    train_s = time.time() - start
    ev = skyfollow.evaluate(lambda o: int(model.predict(o, deterministic=True)[0]), a.env_id,
                            a.eval_episodes, a.eval_seed, config=a.config)
    print(json.dumps({"library": "stable-baselines3", "env_id": a.env_id, "seed": a.seed,
                      "total_timesteps": a.total_timesteps, "train_wall_s": round(train_s, 1),
                      "env_steps_per_s": round(a.total_timesteps / train_s, 1),
                      **{"eval_" + k: v for k, v in ev.items()}}))


if __name__ == "__main__":
    main()
