"""Ray RLlib DQN (double + dueling) on skyfollow's Gymnasium env.

    pip install ./python "ray[rllib]" torch
    python examples/rllib_dqn.py --num-env-runners 2 --env-steps 15000
    python examples/rllib_dqn.py --address 10.77.0.1:6379 ...   # a running cluster
                                                                # (scripts/ray-two-nodes.sh)

Each env runner builds its own `SkyfollowEnv` from the same run config
(`--config`, default configs/small.toml: the hallway at 42x42, 200-step
episodes), so episodes run in the runners' processes, on whichever nodes Ray
places them; the script prints each runner's node. Hyper-parameters follow
the small config where RLlib has the same knob, including the update
rate: one batch-32 update per `--train-frequency` (4) env-steps, the env-steps
split over the runners (`rollout_fragment_length` = 4 / runners).

Training stops once `--env-steps` env-steps were sampled (RLlib counts them
per `algo.train()` iteration of at least 1,000 steps, so it may overshoot by
less than one iteration). Then the learner's module is evaluated greedily in
the driver on `--eval-episodes` episodes of seeds `--eval-seed`.. with
`skyfollow.evaluate` (the follow rate is detected steps / task.max_steps, as
for the other peers). The last line printed is one JSON object like
examples/sb3_dqn.py's.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import time


def make_env(env_config):
    """The skyfollow env as RLlib's CNN encoder takes it: float channels-last."""
    import gymnasium as gym
    import numpy as np

    import skyfollow  # imported in each runner's process

    env = skyfollow.SkyfollowEnv(world=env_config["world"], config=env_config["config"])
    k, h, w = env.observation_space.shape
    space = gym.spaces.Box(0.0, 1.0, (h, w, k), np.float32)
    return gym.wrappers.TransformObservation(env, to_model_obs, space)


def to_model_obs(o):
    """(k, H, W) uint8 -> (H, W, k) float32 in [0, 1]."""
    import numpy as np

    return np.ascontiguousarray(o.transpose(1, 2, 0), np.float32) / 255.0


def where_am_i(_runner=None):
    """This process's Ray node: IP, node id, host and pid."""
    import ray

    return {
        "node_ip": ray.util.get_node_ip_address(),
        "node_id": ray.get_runtime_context().get_node_id()[:12],
        "host": socket.gethostname(),
        "pid": os.getpid(),
    }


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", default="configs/small.toml", help="run config the env is built from")
    p.add_argument("--world", default="hallway", help="world (overrides the config's)")
    p.add_argument("--num-env-runners", type=int, default=2, help="RLlib env runners (0: sample in the driver)")
    p.add_argument("--env-steps", type=int, default=15_000, help="env-steps to sample (train.total_steps)")
    p.add_argument("--iterations", type=int, default=0, help="stop after this many algo.train() calls too (0: no cap)")
    p.add_argument("--train-frequency", type=int, default=4, help="env-steps per update (agent.train_frequency)")
    p.add_argument("--rollout-fragment-length", type=int, default=0,
                   help="env-steps per runner per sampling round (0: train-frequency / runners, "
                        "one update per round); larger rounds cost fewer remote calls and weight syncs")
    p.add_argument("--address", default=None, help="Ray cluster address (default: start a local Ray)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--eval-episodes", type=int, default=10, help="train.eval_episodes (0: no evaluation)")
    p.add_argument("--eval-seed", type=int, default=1_000_000, help="train.eval_seed")
    p.add_argument("--threads", type=int, default=0, help="torch threads of the driver (learner); 0: default")
    a = p.parse_args()

    import ray
    import torch
    from ray.rllib.algorithms.dqn import DQNConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.tune.registry import register_env

    import skyfollow

    if a.threads:
        torch.set_num_threads(a.threads)
    config_path = os.path.abspath(a.config)
    register_env("skyfollow", make_env)
    # A local Ray (no --address) without its dashboard: one process less on a small machine.
    ray.init(address=a.address, **({} if a.address else {"include_dashboard": False}))
    # A sampling round is `fragment` env-steps on each runner, followed by
    # `updates` learner updates, so that there is one update per
    # `--train-frequency` env-steps whatever the round's size. RLlib's
    # `training_intensity` is replayed/sampled steps relative to its "native
    # ratio" train_batch / (fragment * (runners + 1)) (dqn.calculate_rr_weights).
    runners = max(1, a.num_env_runners)
    fragment = a.rollout_fragment_length or max(1, a.train_frequency // runners)
    updates = fragment * runners / a.train_frequency
    if updates < 1 or updates != int(updates):
        p.error(f"--rollout-fragment-length {fragment} x {runners} runner(s) is not a multiple of --train-frequency")
    intensity = None if updates == 1 else updates * 32 / (fragment * (a.num_env_runners + 1))
    algo = (
        DQNConfig()
        .environment("skyfollow", env_config={"world": a.world, "config": config_path})
        .env_runners(num_env_runners=a.num_env_runners, rollout_fragment_length=fragment)
        .debugging(seed=a.seed)
        # skyfollow's network: the Nature-DQN convolutions, 512-wide dueling streams.
        .rl_module(model_config=DefaultModelConfig(
            conv_filters=[[32, 8, 4], [64, 4, 2], [64, 3, 1]], head_fcnet_hiddens=[512]))
        .training(
            double_q=True,
            dueling=True,
            lr=2.5e-4,  # agent.learning_rate
            gamma=0.99,  # agent.gamma
            grad_clip=10.0,  # agent.max_grad_norm
            train_batch_size_per_learner=32,  # agent.batch_size
            training_intensity=intensity,  # `updates` updates per round (above)
            target_network_update_freq=500,  # agent.target_update.every
            num_steps_sampled_before_learning_starts=1000,  # agent.learning_starts
            replay_buffer_config={"type": "PrioritizedEpisodeReplayBuffer", "capacity": 20_000,
                                  "alpha": 0.0, "beta": 0.0},  # uniform, agent.buffer_size
            # agent.exploration: epsilon 1 -> 0.05 over epsilon_fraction 0.4 of the run
            epsilon=[(0, 1.0), (int(0.4 * a.env_steps), 0.05)],
        )
        .build_algo()
    )
    if a.num_env_runners:
        placed = algo.env_runner_group.foreach_env_runner(where_am_i, local_env_runner=False)
    else:
        placed = [where_am_i()]
    print(json.dumps({"driver": where_am_i(), "env_runners": placed,
                      "cluster_nodes": sorted(n["NodeManagerAddress"] for n in ray.nodes() if n["Alive"])}),
          flush=True)

    start = time.time()
    steps, i = 0, 0
    while steps < a.env_steps and (not a.iterations or i < a.iterations):
        r = algo.train()
        i += 1
        runner_results = r.get("env_runners", {})
        steps = int(r.get("num_env_steps_sampled_lifetime") or runner_results.get("num_env_steps_sampled_lifetime", 0))
        print(json.dumps({
            "iteration": i,
            "env_steps": steps,
            "episode_return_mean": runner_results.get("episode_return_mean"),
            "wall_s": round(time.time() - start, 1),
        }), flush=True)
    train_s = time.time() - start

    ev = {}
    if a.eval_episodes:
        module = algo.get_module()
        module.eval()

        def act(obs):
            with torch.no_grad():
                out = module.forward_inference({"obs": torch.from_numpy(to_model_obs(obs)[None])})
            return int(out["actions"][0])

        ev = skyfollow.evaluate(act, "skyfollow/Hallway-v0", a.eval_episodes, a.eval_seed,
                                world=a.world, config=config_path)
    algo.stop()
    ray.shutdown()
    print(json.dumps({"library": "rllib", "seed": a.seed, "num_env_runners": a.num_env_runners,
                      "rollout_fragment_length": fragment, "updates_per_round": int(updates), "iterations": i,
                      "total_timesteps": steps, "train_wall_s": round(train_s, 1),
                      "env_steps_per_s": round(steps / train_s, 1),
                      "env_runner_nodes": sorted({r["node_ip"] for r in placed}),
                      **{"eval_" + k: v for k, v in ev.items()}}), flush=True)


if __name__ == "__main__":
    main()
