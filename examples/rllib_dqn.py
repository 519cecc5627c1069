"""Ray RLlib DQN (double + dueling) on skyfollow's Gymnasium env.

    pip install ./python "ray[rllib]" torch
    python examples/rllib_dqn.py --num-env-runners 2 --iterations 20
    python examples/rllib_dqn.py --address auto ...   # on a running cluster (`ray start --head`)

Each env runner builds its own `SkyfollowEnv` from the same run config
(`--config`, default configs/quickstart.toml), so episodes run in the
runners' processes, on whichever nodes Ray places them. Hyper-parameters
follow the quickstart config where RLlib has the same knob.
"""

from __future__ import annotations

import argparse
import json
import os
import time


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", default="configs/quickstart.toml", help="run config the env is built from")
    p.add_argument("--world", default="hallway", help="world (overrides the config's)")
    p.add_argument("--num-env-runners", type=int, default=2, help="RLlib env runners (0: sample in the driver)")
    p.add_argument("--iterations", type=int, default=20, help="algo.train() calls")
    p.add_argument("--address", default=None, help="Ray cluster address (default: start a local Ray)")
    p.add_argument("--seed", type=int, default=1)
    a = p.parse_args()

    import ray
    from ray.rllib.algorithms.dqn import DQNConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.tune.registry import register_env

    config_path = os.path.abspath(a.config)

    def make_env(env_config):
        import gymnasium as gym
        import numpy as np

        import skyfollow  # imported in each runner's process

        env = skyfollow.SkyfollowEnv(world=env_config["world"], config=env_config["config"])
        # RLlib's CNN encoder takes float images channels-last, (H, W, k).
        k, h, w = env.observation_space.shape
        space = gym.spaces.Box(0.0, 1.0, (h, w, k), np.float32)
        return gym.wrappers.TransformObservation(
            env, lambda o: np.ascontiguousarray(o.transpose(1, 2, 0), np.float32) / 255.0, space
        )

    register_env("skyfollow", make_env)
    ray.init(address=a.address)
    algo = (
        DQNConfig()
        .environment("skyfollow", env_config={"world": a.world, "config": config_path})
        .env_runners(num_env_runners=a.num_env_runners)
        .debugging(seed=a.seed)
        # skyfollow's network: the Nature-DQN convolutions, 512-wide dueling streams.
        .rl_module(model_config=DefaultModelConfig(
            conv_filters=[[32, 8, 4], [64, 4, 2], [64, 3, 1]], head_fcnet_hiddens=[512]))
        .training(
            double_q=True,
            dueling=True,
            lr=2.5e-4,  # agent.learning_rate
            gamma=0.99,  # agent.gamma
            train_batch_size_per_learner=32,  # agent.batch_size
            target_network_update_freq=500,  # agent.target_update.every
            num_steps_sampled_before_learning_starts=1000,  # agent.learning_starts
            replay_buffer_config={"type": "PrioritizedEpisodeReplayBuffer", "capacity": 20_000,
                                  "alpha": 0.0, "beta": 0.0},  # uniform, agent.buffer_size
            epsilon=[(0, 1.0), (6000, 0.05)],  # epsilon_fraction 0.4 of 15,000 steps
        )
        .build_algo()
    )
    start = time.time()
    for i in range(a.iterations):
        r = algo.train()
        runners = r.get("env_runners", {})
        print(json.dumps({
            "iteration": i + 1,
            "env_steps": r.get("num_env_steps_sampled_lifetime"),
            "episode_return_mean": runners.get("episode_return_mean"),
            "wall_s": round(time.time() - start, 1),
        }))
    algo.stop()
    ray.shutdown()


if __name__ == "__main__":
    main()
