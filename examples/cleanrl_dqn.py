"""A single-file, CleanRL-style double + dueling DQN on skyfollow's Gymnasium
env: the same network and update as skyfollow's own D3QN (crates/agent),
in PyTorch, so that the two can be compared on one task.

    pip install ./python torch
    python examples/cleanrl_dqn.py --env-id skyfollow/Hallway-v0 --total-timesteps 15000

Every hyper-parameter is declared in `Args` with its meaning; the defaults
follow configs/small.toml (skyfollow's small RL run) so that
`skyfollow train --config configs/small.toml` is the matching Rust run.
The env reads the same run config (42x42, 200-step episodes in the hallway).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import random
import time

import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

import skyfollow


@dataclasses.dataclass
class Args:
    env_id: str = "skyfollow/Hallway-v0"
    """Gymnasium id of the env (skyfollow/Hallway-v0 or skyfollow/Simple-v0)."""
    config: str = "configs/small.toml"
    """Run config the env is built from ([sim], [task]; the trainer's sections are ignored)."""
    seed: int = 1
    """Seeds torch, the exploration RNG and the envs (sub-env k: seed + k)."""
    num_envs: int = 1
    """Sub-envs of the Rust vector env stepped per iteration (1 = the classic DQN loop)."""
    total_timesteps: int = 15_000
    """Env-steps of the whole run, over all sub-envs (train.total_steps)."""
    learning_rate: float = 2.5e-4
    """Adam's learning rate (agent.learning_rate)."""
    buffer_size: int = 20_000
    """Replay capacity in transitions (agent.buffer_size)."""
    gamma: float = 0.99
    """Discount factor (agent.gamma)."""
    target_network_frequency: int = 500
    """Env-steps between hard copies online -> target (agent.target_update.every)."""
    batch_size: int = 32
    """Transitions per gradient update (agent.batch_size)."""
    start_e: float = 1.0
    """Initial exploration epsilon (agent.exploration.epsilon_start)."""
    end_e: float = 0.05
    """Final epsilon (agent.exploration.epsilon_end)."""
    exploration_fraction: float = 0.4
    """Fraction of total_timesteps over which epsilon decays linearly (epsilon_fraction)."""
    learning_starts: int = 1000
    """Env-steps before the first update (agent.learning_starts)."""
    train_frequency: int = 4
    """One gradient update every this many env-steps (agent.train_frequency)."""
    max_grad_norm: float = 10.0
    """Clip of the global gradient L2 norm (agent.max_grad_norm)."""
    eval_episodes: int = 10
    """Greedy episodes at the end, seeds eval_seed + i (train.eval_episodes)."""
    eval_seed: int = 1_000_000
    """First evaluation seed, apart from training seeds (train.eval_seed)."""
    threads: int = 0
    """torch.set_num_threads (0: torch's default)."""


class DuelingQNetwork(nn.Module):
    """Nature-DQN convolutions, then dueling value and advantage streams of
    512 units each: skyfollow's D3QN network (crates/agent)."""

    def __init__(self, obs_shape, n_actions):
        super().__init__()
        c = obs_shape[0]
        self.conv = nn.Sequential(
            nn.Conv2d(c, 32, 8, stride=4), nn.ReLU(),
            nn.Conv2d(32, 64, 4, stride=2), nn.ReLU(),
            nn.Conv2d(64, 64, 3, stride=1), nn.ReLU(),
            nn.Flatten(),
        )
        with torch.no_grad():
            flat = self.conv(torch.zeros(1, *obs_shape)).shape[1]
        self.value = nn.Sequential(nn.Linear(flat, 512), nn.ReLU(), nn.Linear(512, 1))
        self.advantage = nn.Sequential(nn.Linear(flat, 512), nn.ReLU(), nn.Linear(512, n_actions))

    def forward(self, x):
        h = self.conv(x.float() / 255.0)
        a = self.advantage(h)
        return self.value(h) + a - a.mean(dim=1, keepdim=True)


class Replay:
    """Uniform replay of whole u8 observations (simple rather than lean)."""

    def __init__(self, capacity, obs_shape, rng):
        self.obs = np.zeros((capacity, *obs_shape), np.uint8)
        self.next_obs = np.zeros_like(self.obs)
        self.actions = np.zeros(capacity, np.int64)
        self.rewards = np.zeros(capacity, np.float32)
        self.dones = np.zeros(capacity, np.float32)
        self.capacity, self.size, self.pos, self.rng = capacity, 0, 0, rng

    def add(self, obs, next_obs, action, reward, terminated):
        i = self.pos
        self.obs[i], self.next_obs[i] = obs, next_obs
        self.actions[i], self.rewards[i], self.dones[i] = action, reward, terminated
        self.pos = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, n):
        i = self.rng.integers(0, self.size, size=n)
        t = torch.from_numpy
        return t(self.obs[i]), t(self.actions[i]), t(self.rewards[i]), t(self.next_obs[i]), t(self.dones[i])


def linear_schedule(start, end, duration, t):
    return max(end, start + (end - start) * t / duration)




def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    for f in dataclasses.fields(Args):
        p.add_argument("--" + f.name.replace("_", "-"), type=type(f.default), default=f.default)
    args = Args(**vars(p.parse_args()))
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    if args.threads:
        torch.set_num_threads(args.threads)
    rng = np.random.default_rng(args.seed)

    envs = gym.make_vec(args.env_id, num_envs=args.num_envs, vectorization_mode="vector_entry_point",
                        config=args.config)
    shape, n_actions = envs.single_observation_space.shape, envs.single_action_space.n
    q, target = DuelingQNetwork(shape, n_actions), DuelingQNetwork(shape, n_actions)
    target.load_state_dict(q.state_dict())
    optimizer = torch.optim.Adam(q.parameters(), lr=args.learning_rate)
    rb = Replay(args.buffer_size, shape, rng)

    start = time.time()
    obs, _ = envs.reset(seed=args.seed)
    # Next-step autoreset: the step after an episode's end only resets that
    # sub-env, and is no transition to learn from.
    just_reset = np.zeros(args.num_envs, bool)
    episodes, step = 0, 0
    while step < args.total_timesteps:
        eps = linear_schedule(args.start_e, args.end_e, args.exploration_fraction * args.total_timesteps, step)
        if rng.random() < eps:
            actions = rng.integers(0, n_actions, size=args.num_envs)
        else:
            with torch.no_grad():
                actions = q(torch.from_numpy(obs)).argmax(dim=1).numpy()
        next_obs, rewards, terminated, truncated, _ = envs.step(actions)
        for k in range(args.num_envs):
            if not just_reset[k]:
                rb.add(obs[k], next_obs[k], actions[k], rewards[k], terminated[k])
        done = terminated | truncated
        episodes += int(done.sum())
        just_reset = done
        obs = next_obs
        for _ in range(args.num_envs):  # keep one update per train_frequency env-steps
            step += 1
            if step > args.learning_starts and step % args.train_frequency == 0:
                o, a, r, o2, d = rb.sample(args.batch_size)
                with torch.no_grad():  # double DQN: online picks, target values
                    best = q(o2).argmax(dim=1, keepdim=True)
                    y = r + args.gamma * target(o2).gather(1, best).squeeze(1) * (1.0 - d)
                loss = F.smooth_l1_loss(q(o).gather(1, a[:, None]).squeeze(1), y)
                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(q.parameters(), args.max_grad_norm)
                optimizer.step()
            if step % args.target_network_frequency == 0:
                target.load_state_dict(q.state_dict())
    train_s = time.time() - start
    with torch.no_grad():
        ev = skyfollow.evaluate(lambda o: int(q(torch.from_numpy(o)[None]).argmax()), args.env_id,
                                args.eval_episodes, args.eval_seed, config=args.config)
    print(json.dumps({"library": "cleanrl-style (torch)", "env_id": args.env_id, "seed": args.seed,
                      "total_timesteps": step, "episodes": episodes, "train_wall_s": round(train_s, 1),
                      "env_steps_per_s": round(step / train_s, 1), **{"eval_" + k: v for k, v in ev.items()}}))


if __name__ == "__main__":
    main()
