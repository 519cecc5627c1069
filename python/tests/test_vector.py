"""The Rust vector env: Gymnasium's make_vec, next-step autoreset, and every
sub-env equal to a single env of the matching seed."""

import gymnasium
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import skyfollow


def make_vec(n, **kw):
    return gymnasium.make_vec(
        "skyfollow/Hallway-v0", num_envs=n, vectorization_mode="vector_entry_point", **kw
    )


def test_make_vec_gives_the_rust_vector_env():
    envs = make_vec(4)
    assert isinstance(envs.unwrapped, skyfollow.SkyfollowVectorEnv)
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert envs.single_observation_space.shape == (4, 84, 84)
    assert envs.observation_space.shape == (4, 4, 84, 84)
    assert envs.action_space == gymnasium.spaces.MultiDiscrete([8] * 4)
    obs, info = envs.reset(seed=0)
    assert obs.shape == (4, 4, 84, 84) and obs.dtype == np.uint8
    assert obs.flags.c_contiguous and obs.flags.owndata
    obs2, r, term, trunc, info = envs.step(envs.action_space.sample())
    assert r.shape == term.shape == trunc.shape == (4,)
    assert info["box"].shape == (4, 4) and info["_box"].dtype == bool
    assert not np.shares_memory(obs, obs2), "a step must not overwrite the previous batch"


def single_with_next_step_autoreset(seed, actions):
    """What sub-env k must produce: a single env of seed s + k, reset
    (unseeded) on the step after each episode's end, reward 0 there."""
    env = skyfollow.SkyfollowEnv(world="hallway", config={"task.max_steps": 25})
    obs, info = env.reset(seed=seed)
    out, done = [(obs, 0.0, False, False, info)], False
    for a in actions:
        if done:
            obs, info = env.reset()
            r, term, trunc = 0.0, False, False
        else:
            obs, r, term, trunc, info = env.step(int(a))
        done = term or trunc
        out.append((obs, r, term, trunc, info))
    return out


@pytest.mark.parametrize("num_threads", [1, 2])
def test_sub_env_k_equals_a_single_env_of_seed_s_plus_k(num_threads, rng):
    n, steps, s = 5, 80, 40
    envs = make_vec(n, config={"task.max_steps": 25}, num_threads=num_threads)
    actions = rng.integers(0, 8, size=(steps, n))
    obs, info = envs.reset(seed=s)
    batches = [(obs, np.zeros(n), np.zeros(n, bool), np.zeros(n, bool), info)]
    for t in range(steps):
        batches.append(envs.step(actions[t]))
    ends = 0
    for k in range(n):
        want = single_with_next_step_autoreset(s + k, actions[:, k])
        for t, (obs, r, term, trunc, info) in enumerate(want):
            got_obs, got_r, got_term, got_trunc, got_info = batches[t]
            where = f"env {k}, step {t}"
            np.testing.assert_array_equal(got_obs[k], obs, err_msg=where)
            assert (got_r[k], got_term[k], got_trunc[k]) == (r, term, trunc), where
            assert got_info["detected"][k] == info["detected"], where
            assert got_info["collision"][k] == info["collision"], where
            assert got_info["step"][k] == info["step"], where
            assert got_info["episode_seed"][k] == info["episode_seed"], where
            assert got_info["_box"][k] == ("box" in info), where
            if "box" in info:
                np.testing.assert_array_equal(got_info["box"][k], info["box"], err_msg=where)
            ends += term or trunc
    assert ends >= n, "the test should cross episode ends (autoreset)"


def test_seed_list_and_unseeded_reset():
    envs = skyfollow.SkyfollowVectorEnv(num_envs=2, world="hallway")
    obs, info = envs.reset(seed=[9, 3])
    single = skyfollow.SkyfollowEnv(world="hallway")
    np.testing.assert_array_equal(obs[1], single.reset(seed=3)[0])
    obs, info = envs.reset()
    assert list(info["episode_seed"]) == [skyfollow.next_episode_seed(s, 1) for s in (9, 3)]
    np.testing.assert_array_equal(obs[1], single.reset()[0])


def python_runs_during(call):
    """How many times the main thread runs while another thread is inside
    ``call()``. The switch interval is raised so that the interpreter never
    preempts a thread holding the GIL: the main thread runs during ``call``
    only if ``call`` releases it (the main loop releases it by sleeping)."""
    import sys
    import threading
    import time

    span, done = [], threading.Event()

    def worker():
        t0 = time.perf_counter()
        call()
        span.extend([t0, time.perf_counter()])
        done.set()

    old = sys.getswitchinterval()
    sys.setswitchinterval(30.0)
    try:
        stamps = []
        t = threading.Thread(target=worker)
        t.start()
        while not done.is_set():
            stamps.append(time.perf_counter())
            time.sleep(1e-4)
        t.join()
    finally:
        sys.setswitchinterval(old)
    return sum(span[0] < s < span[1] for s in stamps)


def test_steps_release_the_gil():
    """Python runs in another thread while Rust steps the envs; a C call
    that holds the GIL (sorting a list) lets none run, so the check can fail."""
    envs = skyfollow.SkyfollowVectorEnv(num_envs=2, world="hallway",
                                        config={"sim.width": 640, "sim.height": 640})
    envs.reset(seed=0)
    assert python_runs_during(lambda: [envs.step(np.zeros(2, np.int64)) for _ in range(3)]) > 0
    rng = np.random.default_rng(0)
    big = rng.permutation(1_000_000).tolist()
    assert python_runs_during(lambda: sorted(big)) == 0
