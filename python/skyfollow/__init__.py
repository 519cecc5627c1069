"""skyfollow's person-following drone task as Gymnasium environments.

``import skyfollow`` registers the built-in worlds with Gymnasium::

    import gymnasium, skyfollow
    env = gymnasium.make("skyfollow/Hallway-v0")
    envs = gymnasium.make_vec("skyfollow/Hallway-v0", num_envs=8,
                              vectorization_mode="vector_entry_point")

The env is the Rust follow task itself (crates/task): same observations,
reward, termination and episodes per seed as ``skyfollow train``/``eval``.
``skyfollow.Policy.load(path)`` flies a trained follower (``models/``) on
them::

    policy = skyfollow.Policy.load("models/hallway.safetensors")
    env = gymnasium.make("skyfollow/Hallway-v0", overrides=policy.env_overrides())
    skyfollow.evaluate(policy.act, "skyfollow/Hallway-v0", overrides=policy.env_overrides())

See docs/python.md.
"""

from gymnasium.envs.registration import register, registry

from skyfollow._skyfollow import next_episode_seed
from skyfollow.env import SkyfollowEnv
from skyfollow.evaluate import evaluate
from skyfollow.policy import Policy
from skyfollow.vector import SkyfollowVectorEnv

__all__ = ["SkyfollowEnv", "SkyfollowVectorEnv", "Policy", "evaluate", "next_episode_seed", "ENV_IDS"]

#: The registered ids and the world each one runs (``generated``: the
#: generated world of each episode's seed, from the config's ``[worlds]``).
ENV_IDS = {
    "skyfollow/Hallway-v0": "hallway",
    "skyfollow/Simple-v0": "simple",
    "skyfollow/Generated-v0": "generated",
}

for _id, _world in ENV_IDS.items():
    if _id not in registry:  # importing twice (reloads) must not warn
        register(
            id=_id,
            entry_point="skyfollow.env:SkyfollowEnv",
            vector_entry_point="skyfollow.vector:SkyfollowVectorEnv",
            kwargs={"world": _world},
            # No max_episode_steps: the Rust task truncates at
            # task.max_steps itself, and a TimeLimit on top would be a
            # second, possibly different, limit.
        )
