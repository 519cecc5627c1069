"""What the single and the vector env share: config kwargs and spaces."""

from __future__ import annotations

import os
from typing import Any, Mapping

import numpy as np
from gymnasium import spaces


def split_config(config: Any, overrides: Mapping[str, Any] | None):
    """``config`` is a run-config TOML path or a dict of overrides (or
    None); ``overrides`` a dict applied on top. Returns ``(path, dict)``."""
    if overrides is not None and not isinstance(overrides, Mapping):
        raise TypeError(f"overrides: expected a dict of config keys, got {type(overrides).__name__}")
    if config is None or isinstance(config, Mapping):
        merged = dict(config or {})
        merged.update(overrides or {})
        return None, (merged or None)
    if isinstance(config, (str, os.PathLike)):
        return os.fspath(config), (dict(overrides) if overrides else None)
    raise TypeError(
        f"config: expected a TOML file path or a dict of config keys, got {type(config).__name__}"
    )


def spaces_of(spec) -> tuple[spaces.Box, spaces.Discrete, list]:
    """Gymnasium's spaces from the Rust env's ``spec()``."""
    n, shape, actions = spec
    obs = spaces.Box(low=0, high=255, shape=tuple(shape), dtype=np.uint8)
    return obs, spaces.Discrete(n), [tuple(a) for a in actions]


def check_render_mode(render_mode: str | None, modes: list[str]) -> None:
    if render_mode is not None and render_mode not in modes:
        raise ValueError(f"render_mode: {render_mode!r} is not one of {modes} (or None)")


def check_action(action: Any, n: int, name: str = "action") -> int:
    """An action as an int in ``0..n``; a ``TypeError``/``ValueError`` that
    names it otherwise (floats, bools and strings are not actions)."""
    if isinstance(action, np.ndarray) and action.ndim == 0:
        action = action[()]
    if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)):
        raise TypeError(
            f"{name}: expected an integer in 0..{n - 1}, got {action!r} ({type(action).__name__})"
        )
    a = int(action)
    if not 0 <= a < n:
        raise ValueError(f"{name} {a} is out of range: the action space has {n} actions (0..{n})")
    return a


def check_seed(seed: Any, name: str = "seed") -> int | None:
    """``None`` or an int in ``0..2**64`` (Rust's episode seeds are u64)."""
    if seed is None:
        return None
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"{name}: expected an integer in 0..2**64 or None, got {seed!r} ({type(seed).__name__})")
    if not 0 <= int(seed) < 2**64:
        raise ValueError(f"{name}: {int(seed)} is outside 0..2**64")
    return int(seed)
