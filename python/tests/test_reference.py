"""Bit for bit against Rust: the episode of a seed through the bindings
equals the episode that examples/reference.rs plays with the crates
directly (the way `skyfollow train` builds the env), same action rule.

Needs cargo (it builds the example): skipped without it, unless
SKYFOLLOW_REQUIRE_REFERENCE=1 (CI), where a missing cargo fails."""

import hashlib
import json
import pathlib
import struct
import subprocess

import pytest

import skyfollow
from conftest import require_cargo

CRATE = pathlib.Path(__file__).resolve().parents[1]


def f32_bits(x):
    return struct.unpack("<I", struct.pack("<f", x))[0]


def rust_episode(world, seed, steps):
    out = subprocess.run(
        [require_cargo(), "run", "--quiet", "--release", "--manifest-path", str(CRATE / "Cargo.toml"),
         "--example", "reference", "--", world, str(seed), str(steps)],
        check=True, capture_output=True, text=True,
    ).stdout
    return [json.loads(line) for line in out.splitlines()]


@pytest.mark.parametrize(
    "world, seed", [("hallway", 5), ("simple", 123456789), ("generated", 42)]
)
def test_python_episode_equals_rust_episode(world, seed):
    want = rust_episode(world, seed, 200)
    env = skyfollow.SkyfollowEnv(world=world)
    n = env.action_space.n
    obs, info = env.reset(seed=seed)
    got = [(obs, 0.0, False, False, info)]
    for t in range(len(want) - 1):
        obs, r, term, trunc, info = env.step((7 * t + 3) % n)
        got.append((obs, r, term, trunc, info))
    assert len(want) > 5
    for w, (obs, r, term, trunc, info) in zip(want, got):
        t = w["t"]
        assert hashlib.sha256(obs.tobytes()).hexdigest() == w["obs_sha256"], f"obs at step {t}"
        assert f32_bits(r) == w["reward_bits"], f"reward at step {t}"
        assert (term, trunc) == (w["terminated"], w["truncated"]), f"ends at step {t}"
        assert (info["detected"], info["collision"]) == (w["detected"], w["collision"]), t
        if w["box_bits"] is None:
            assert "box" not in info
        else:
            assert [f32_bits(float(v)) for v in info["box"]] == w["box_bits"], f"box at step {t}"
