"""``SkyfollowVectorEnv``: N follow-task envs stepped in Rust on a thread pool."""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from skyfollow import _skyfollow
from skyfollow._common import check_render_mode, check_seed, spaces_of, split_config


class SkyfollowVectorEnv(VectorEnv):
    """``num_envs`` copies of :class:`skyfollow.SkyfollowEnv` (same kwargs),
    stepped together in Rust: one call per batch, the GIL released while a
    rayon pool of ``num_threads`` threads (default: the machine's cores)
    steps the envs, each writing its observation straight into its row of
    the batch. Every call returns new arrays, so holding on to the previous
    step's observation (replay buffers) is safe.

    Autoreset is Gymnasium's next-step mode: the step after an env
    terminates or truncates ignores that env's action and returns its reset
    observation with reward 0. ``reset(seed=s)`` seeds env ``k`` with
    ``s + k`` (the single env's episode of that seed); a list seeds each.
    ``info`` holds per-env arrays with Gymnasium's ``_key`` masks.
    """

    metadata = {
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": ["rgb_array"],
        "render_fps": 4,
    }

    def __init__(
        self,
        num_envs: int = 1,
        world: str | None = None,
        config: str | Mapping[str, Any] | None = None,
        overrides: Mapping[str, Any] | None = None,
        render_mode: str | None = None,
        num_threads: int | None = None,
    ):
        check_render_mode(render_mode, self.metadata["render_modes"])
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs: expected a positive integer, got {num_envs!r}")
        path, over = split_config(config, overrides)
        self._core = _skyfollow.VecEnv(int(num_envs), path, over, world, num_threads)
        self.num_envs = int(num_envs)
        obs, act, self.actions = spaces_of(self._core.spec())
        self.single_observation_space, self.single_action_space = obs, act
        self.observation_space = batch_space(obs, self.num_envs)
        self.action_space = batch_space(act, self.num_envs)
        self.render_mode = render_mode
        self.num_threads = self._core.num_threads

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ):
        if options:
            raise ValueError(f"options: {sorted(options)} are not supported (this env takes none)")
        if isinstance(seed, (list, tuple)):
            if len(seed) != self.num_envs:
                raise ValueError(f"seed: expected {self.num_envs} seeds (one per env), got {len(seed)}")
            seeds = [check_seed(s, f"seed[{k}]") for k, s in enumerate(seed)]
            super().reset(seed=None)
        else:
            seed = check_seed(seed)
            if seed is not None and seed + self.num_envs > 2**64:
                raise ValueError(f"seed: {seed} + {self.num_envs} envs runs past 2**64")
            super().reset(seed=seed)
            if seed is None and not self._core.started:
                seed = int(self.np_random.integers(2**63))
            seeds = [None] * self.num_envs if seed is None else [seed + k for k in range(self.num_envs)]
        obs, _, _, _, info = self._core.reset(seeds)
        return obs, info

    def step(self, actions):
        a = np.asarray(actions)
        if a.shape != (self.num_envs,):
            raise ValueError(f"actions: expected shape ({self.num_envs},), got {a.shape}")
        if a.dtype.kind not in "iu":
            raise TypeError(f"actions: expected integers, got dtype {a.dtype}")
        # Rust checks the range and names the first bad action.
        return self._core.step(a.astype(np.int64, copy=False))

    def render(self) -> tuple[np.ndarray, ...] | None:
        """Every env's RGB scene, as ``SyncVectorEnv.render`` returns them."""
        if self.render_mode is None:
            return None
        return tuple(self._core.render(k) for k in range(self.num_envs))
