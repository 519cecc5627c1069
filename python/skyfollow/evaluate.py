"""Greedy evaluation with the follow rate, for the examples and comparisons."""

from __future__ import annotations

from typing import Any, Callable

import gymnasium as gym
import numpy as np


def evaluate(
    act: Callable[[np.ndarray], int],
    env_id: str = "skyfollow/Hallway-v0",
    episodes: int = 10,
    seed: int = 1_000_000,
    **make_kwargs: Any,
) -> dict[str, float]:
    """Plays ``episodes`` episodes, episode ``i`` from seed ``seed + i``
    (``skyfollow eval``'s seeds), choosing ``act(obs)`` each step.

    The follow rate is detected steps / ``task.max_steps``: an episode cut
    short by a collision counts its missing steps as not followed, so a
    policy cannot score by crashing early while the person is in view
    (``skyfollow eval``'s tracking rate divides by the episode's length).
    """
    env = gym.make(env_id, **make_kwargs)
    max_steps = env.unwrapped.max_steps
    returns, lengths, follow, collisions = [], [], [], 0
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + i)
        ret, detected, length, done = 0.0, 0, 0, False
        while not done:
            obs, r, term, trunc, info = env.step(act(obs))
            ret, length, done = ret + r, length + 1, term or trunc
            detected += bool(info["detected"])
            collisions += bool(info["collision"])
        returns.append(ret)
        lengths.append(length)
        follow.append(detected / max_steps)
    env.close()
    return {
        "mean_return": float(np.mean(returns)),
        "mean_length": float(np.mean(lengths)),
        "follow_rate": float(np.mean(follow)),
        "collision_rate": collisions / episodes,
    }
