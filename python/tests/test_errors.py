"""Bad input raises a Python exception that names it; the env survives."""

import gymnasium
import numpy as np
import pytest

import skyfollow


def test_unknown_keyword_is_named():
    with pytest.raises(TypeError, match="colour"):
        gymnasium.make("skyfollow/Hallway-v0", colour="red")
    with pytest.raises(TypeError, match="colour"):
        gymnasium.make_vec("skyfollow/Hallway-v0", num_envs=2, vectorization_mode="vector_entry_point", colour=1)


@pytest.mark.parametrize(
    "config, named",
    [
        ({"task.max_stepz": 3}, "max_stepz"),
        ({"task": {"reward": {"colision": -1.0}}}, "colision"),
        ({"task.max_steps": 0}, "task.max_steps"),
        ({"task.max_steps": "many"}, "many"),
        ({"sim.fov_deg": 200.0}, "sim.fov_deg"),
        ({"detector.kind": "yolo"}, "detector.kind"),
        ({"agent.learning_rate": 0.1}, "agent"),
        ({"wrold": "hallway"}, "wrold"),
        ({"task.control_period": object()}, "task.control_period"),
    ],
)
def test_bad_config_is_named(config, named):
    with pytest.raises((ValueError, TypeError), match=named):
        skyfollow.SkyfollowEnv(world="hallway", config=config)


def test_bad_files_and_worlds_are_named(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[task]\nmax_stepz = 3\n")
    with pytest.raises(ValueError, match="max_stepz") as e:
        skyfollow.SkyfollowEnv(config=str(bad))
    assert "bad.toml" in str(e.value)
    with pytest.raises(ValueError, match="missing.toml"):
        skyfollow.SkyfollowEnv(config=str(tmp_path / "missing.toml"))
    with pytest.raises(ValueError, match="atlantis"):
        skyfollow.SkyfollowEnv(world="atlantis")
    with pytest.raises(TypeError, match="config"):
        skyfollow.SkyfollowEnv(config=42)
    with pytest.raises(ValueError, match="render_mode"):
        skyfollow.SkyfollowEnv(render_mode="human")


@pytest.mark.parametrize(
    "action, error, named",
    [
        (8, ValueError, "8 is out of range"),
        (-1, ValueError, "-1 is out of range"),
        (2**70, ValueError, "out of range"),
        (1.0, TypeError, "1.0"),
        ("0", TypeError, "str"),
        (True, TypeError, "bool"),
        (None, TypeError, "None"),
        (np.array([1, 2]), TypeError, "ndarray"),
    ],
)
def test_bad_action_is_named_and_the_env_survives(action, error, named):
    env = skyfollow.SkyfollowEnv(world="hallway")
    env.reset(seed=0)
    with pytest.raises(error, match=named):
        env.step(action)
    # The failed call changed nothing: the episode goes on as a twin's does.
    twin = skyfollow.SkyfollowEnv(world="hallway")
    twin.reset(seed=0)
    np.testing.assert_array_equal(env.step(np.int64(3))[0], twin.step(3)[0])


def test_numpy_integer_actions_are_accepted():
    env = skyfollow.SkyfollowEnv(world="hallway")
    env.reset(seed=0)
    for a in (np.int64(1), np.uint8(2), np.array(3)):
        env.step(a)


def test_bad_vector_actions_are_named():
    envs = skyfollow.SkyfollowVectorEnv(num_envs=3, world="hallway")
    envs.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions\[1\] = 9"):
        envs.step(np.array([0, 9, 0]))
    with pytest.raises(ValueError, match="shape"):
        envs.step(np.array([0, 1]))
    with pytest.raises(TypeError, match="float"):
        envs.step(np.array([0.0, 1.0, 2.0]))
    with pytest.raises(ValueError, match="seeds"):
        envs.reset(seed=[1, 2])
    with pytest.raises(ValueError, match="num_envs"):
        skyfollow.SkyfollowVectorEnv(num_envs=0)
    envs.step(np.array([0, 1, 2]))


def test_bad_seeds_are_named():
    env = skyfollow.SkyfollowEnv(world="hallway")
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=-1)
    with pytest.raises(TypeError, match="seed"):
        env.reset(seed=1.5)
    envs = skyfollow.SkyfollowVectorEnv(num_envs=2, world="hallway")
    with pytest.raises(ValueError, match=r"seed\[1\]"):
        envs.reset(seed=[0, -3])
    env.reset(seed=2**64 - 1)
