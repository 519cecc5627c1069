"""The single env: Gymnasium's contract, determinism, the task's ends."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import skyfollow
from conftest import IDS, run_actions, same_info


@pytest.mark.parametrize("env_id", IDS)
def test_check_env_passes(env_id):
    env = gymnasium.make(env_id, render_mode="rgb_array")
    assert env.observation_space == gymnasium.spaces.Box(0, 255, (4, 84, 84), np.uint8)
    assert env.action_space == gymnasium.spaces.Discrete(len(env.unwrapped.actions))
    check_env(env.unwrapped, skip_render_check=False)


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_same_episode(env_id, rng):
    actions = rng.integers(0, 8, size=60)
    a = run_actions(gymnasium.make(env_id), 7, actions)
    b = run_actions(gymnasium.make(env_id), 7, actions)
    c = run_actions(gymnasium.make(env_id), 8, actions)
    assert len(a) == len(b)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x[0], y[0])
        assert x[1:4] == y[1:4]
        same_info(x[4], y[4])
    assert not np.array_equal(a[0][0], c[0][0]), "seeds 7 and 8 start alike"


def test_unseeded_reset_continues_the_seed_sequence():
    env = gymnasium.make("skyfollow/Hallway-v0")
    env.reset(seed=11)
    obs1, info1 = env.reset()
    obs2, info2 = env.reset()
    assert info1["episode_seed"] == skyfollow.next_episode_seed(11, 1)
    assert info2["episode_seed"] == skyfollow.next_episode_seed(11, 2)
    fresh = gymnasium.make("skyfollow/Hallway-v0")
    obs, _ = fresh.reset(seed=skyfollow.next_episode_seed(11, 2))
    np.testing.assert_array_equal(obs2, obs)
    # A new env never seeded: the first seed comes from np_random.
    a, b = gymnasium.make("skyfollow/Hallway-v0"), gymnasium.make("skyfollow/Hallway-v0")
    a.reset(seed=3)
    b.reset(seed=3)
    np.testing.assert_array_equal(a.reset()[0], b.reset()[0])


def test_collision_ends_with_minus_ten_and_terminated():
    env = gymnasium.make("skyfollow/Hallway-v0")
    env.reset(seed=1)
    fastest = max(range(env.action_space.n), key=lambda a: env.unwrapped.actions[a][0])
    for _ in range(env.unwrapped.max_steps):
        obs, r, term, trunc, info = env.step(fastest)
        if term or trunc:
            break
    assert term and not trunc, "flying straight at full speed never collided"
    assert r == -10.0 and info["collision"]
    # Stepping on is misuse, a RuntimeError naming reset().
    with pytest.raises(RuntimeError, match="reset"):
        env.step(0)
    with pytest.raises(gymnasium.error.ResetNeeded):
        gymnasium.make("skyfollow/Hallway-v0").step(0)  # Gymnasium's own check


def test_step_limit_truncates():
    env = gymnasium.make("skyfollow/Simple-v0", config={"task.max_steps": 3})
    env.reset(seed=2)
    ends = [env.step(4)[2:4] for _ in range(3)]
    assert ends == [(False, False), (False, False), (False, True)]


def test_info_and_render():
    env = gymnasium.make("skyfollow/Hallway-v0", render_mode="rgb_array")
    obs, info = env.reset(seed=1)
    assert obs.dtype == np.uint8 and obs.shape == (4, 84, 84)
    assert info["detected"] and not info["collision"], "the person starts in view"
    box = info["box"]
    assert box.shape == (4,) and 0 <= box[0] < box[2] <= 1 and 0 <= box[1] < box[3] <= 1
    assert 0 < info["person_distance"] < 10 and info["step"] == 0
    frame = env.render()
    assert frame.shape == (84, 84, 3) and frame.dtype == np.uint8 and frame.std() > 0
    # Rendering does not disturb the episode.
    twin = gymnasium.make("skyfollow/Hallway-v0")
    twin.reset(seed=1)
    np.testing.assert_array_equal(env.step(0)[0], twin.step(0)[0])


def test_config_file_and_overrides(tmp_path):
    import pathlib

    root = pathlib.Path(__file__).resolve().parents[2]
    env = gymnasium.make("skyfollow/Hallway-v0", config=root / "configs" / "small.toml")
    assert env.unwrapped.world == "hallway"
    small = gymnasium.make(
        "skyfollow/Hallway-v0",
        config={"task": {"observation": {"width": 42, "height": 42}}, "task.observation.stack": 2},
    )
    assert small.observation_space.shape == (2, 42, 42)
    assert small.reset(seed=0)[0].shape == (2, 42, 42)
    f = tmp_path / "run.toml"
    f.write_text('world = "simple"\nseed = 4\n[task]\nmax_steps = 9\n[agent]\nlearning_rate = 0.1\n')
    env = skyfollow.SkyfollowEnv(config=str(f), overrides={"task.max_steps": 5})
    assert env.world == "simple" and env.max_steps == 5
