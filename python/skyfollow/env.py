"""``SkyfollowEnv``: one follow-task env, Gymnasium's ``Env`` over Rust."""

from __future__ import annotations

from typing import Any, Mapping

import gymnasium as gym
import numpy as np

from skyfollow import _skyfollow
from skyfollow._common import check_action, check_render_mode, check_seed, spaces_of, split_config


def _split(row: dict):
    """Rust's row -> ``(reward, terminated, truncated, info)``. The seed is a
    ``np.uint64`` so that batching infos (``SyncVectorEnv``) keeps all 64 bits."""
    reward, terminated, truncated = row.pop("reward"), row.pop("terminated"), row.pop("truncated")
    row["episode_seed"] = np.uint64(row["episode_seed"])
    return reward, terminated, truncated, row


class SkyfollowEnv(gym.Env):
    """The follow task of ``crates/task`` on the embedded simulator with the
    ground-truth detector, as ``skyfollow train`` builds it.

    Args:
        world: a built-in world (``hallway``, ``simple``, ``tiny``) or a world
            file; overrides the config's ``world``.
        config: a run-config TOML path (``configs/hallway.toml``; the trainer's
            sections are ignored) or a dict of overrides with its keys, nested
            (``{"task": {"max_steps": 100}}``) or dotted (``{"task.max_steps": 100}``).
        overrides: a dict of overrides applied on top of ``config``.
        render_mode: ``None`` or ``"rgb_array"`` (the drone camera's RGB scene).

    Observations are ``(k, H, W)`` uint8 stacks (default ``(4, 84, 84)``),
    actions index the config's action table (``self.actions``: forward m/s,
    vertical m/s, yaw rate deg/s). ``reset(seed=s)`` gives Rust's episode of
    seed ``s``; ``reset()`` without a seed continues with
    ``next_episode_seed(s, 1)``, ``next_episode_seed(s, 2)``, ... (before any
    seed, ``s`` is drawn from ``self.np_random``). ``info`` has ``detected``,
    ``collision``, ``step``, ``episode_seed``, ``person_distance`` (m), and
    ``box`` (x_min, y_min, x_max, y_max in [0, 1]) and ``centring_error``
    when the person is detected.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        world: str | None = None,
        config: str | Mapping[str, Any] | None = None,
        overrides: Mapping[str, Any] | None = None,
        render_mode: str | None = None,
    ):
        check_render_mode(render_mode, self.metadata["render_modes"])
        path, over = split_config(config, overrides)
        self._core = _skyfollow.Env(path, over, world)
        self.observation_space, self.action_space, self.actions = spaces_of(self._core.spec())
        self.render_mode = render_mode
        self.world = self._core.world
        self.max_steps = self._core.max_steps

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        seed = check_seed(seed)
        super().reset(seed=seed)
        if options:
            raise ValueError(f"options: {sorted(options)} are not supported (this env takes none)")
        if seed is None and not self._core.started:
            seed = int(self.np_random.integers(2**63))
        obs, info = self._core.reset(seed)
        return obs, _split(info)[3]

    def step(self, action):
        obs, info = self._core.step(check_action(action, self.action_space.n))
        return (obs, *_split(info))

    def render(self) -> np.ndarray | None:
        """The drone camera's RGB scene, ``(H, W, 3)`` uint8, at the
        simulator's resolution (``sim.width`` x ``sim.height``)."""
        if self.render_mode is None:
            gym.logger.warn("render() called with render_mode=None: pass render_mode='rgb_array'")
            return None
        return self._core.render()
