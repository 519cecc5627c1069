import os
import shutil

import numpy as np
import pytest

import skyfollow  # noqa: F401  (registers the ids)

IDS = list(skyfollow.ENV_IDS)


def run_actions(env, seed, actions):
    """Resets ``env`` with ``seed`` and plays ``actions`` until the episode
    ends; returns every (obs, reward, terminated, truncated, info)."""
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, False, False, info)]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs, r, term, trunc, info))
        if term or trunc:
            break
    return out


def same_info(a, b):
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def require_cargo():
    """cargo's path; the test is skipped without it, unless
    SKYFOLLOW_REQUIRE_REFERENCE=1 (CI), where a missing cargo fails."""
    cargo = shutil.which("cargo")
    if cargo is None:
        if os.environ.get("SKYFOLLOW_REQUIRE_REFERENCE") == "1":
            pytest.fail("cargo is not on PATH but SKYFOLLOW_REQUIRE_REFERENCE=1")
        pytest.skip("cargo is not on PATH: cannot build the Rust reference")
    return cargo
