"""``skyfollow.Policy`` against the Rust policy, on the shipped followers.

For each ``models/*.safetensors``: the policy flies an episode of the
Python env made with ``env_overrides()``; the Rust CLI computes its own
Q-values of those observations and of random ones (``skyfollow export
q-values``: ``Policy::q_values``, batch 1) and flies the same episode
itself (``skyfollow export observations``). Held to:

- max |Q_python - Q_rust| <= 1e-4 of the Q scale (max |Q_rust|), the
  tolerance of the ONNX check (docs/deploy.md);
- the same greedy action wherever Rust's top-2 gap exceeds that tolerance;
- on the flown episode, Rust's greedy action equal to Python's at every
  step, and the Rust-flown episode's observations equal to the
  Python-flown ones bit for bit (so ``env_overrides()`` gives the task
  ``skyfollow eval --policy`` fits to the file).

Needs cargo (it builds the root workspace's ``skyfollow`` binary, a no-op in
CI after ``cargo test``; SKYFOLLOW_BIN names one instead): skipped without
it, unless SKYFOLLOW_REQUIRE_REFERENCE=1.
"""

import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

import skyfollow
from conftest import require_cargo

ROOT = pathlib.Path(__file__).resolve().parents[2]
MODELS = sorted((ROOT / "models").glob("*.safetensors"))
#: The world each shipped follower is flown in here.
WORLDS = {"simple": "simple", "hallway": "hallway", "general": "generated", "follower": "generated"}
TOL_REL = 1e-4
STEPS = 120
SEED = 1000


@pytest.fixture(scope="module")
def skyfollow_bin():
    if os.environ.get("SKYFOLLOW_BIN"):
        return os.environ["SKYFOLLOW_BIN"]
    cargo = require_cargo()
    subprocess.run([cargo, "build", "-q", "-p", "skyfollow", "--bin", "skyfollow"], cwd=ROOT, check=True)
    meta = subprocess.run([cargo, "metadata", "--format-version", "1", "--no-deps"], cwd=ROOT,
                          check=True, capture_output=True, text=True).stdout
    return str(pathlib.Path(json.loads(meta)["target_directory"]) / "debug" / "skyfollow")


def rust(binary, *args):
    r = subprocess.run([binary, *map(str, args)], capture_output=True, text=True)
    assert r.returncode == 0, f"skyfollow {args}: {r.stderr}"


def test_the_shipped_followers_are_there():
    assert {p.stem for p in MODELS} == set(WORLDS)


@pytest.mark.parametrize("path", MODELS, ids=lambda p: p.stem)
def test_policy_flies_as_the_rust_policy(path, skyfollow_bin, tmp_path):
    policy = skyfollow.Policy.load(path)
    world = WORLDS[path.stem]
    env = skyfollow.SkyfollowEnv(world=world, overrides={**policy.env_overrides(), "task.max_steps": STEPS})
    assert env.observation_space.shape == policy.observation_shape
    np.testing.assert_array_equal(env.actions, np.float32(policy.actions))
    obs, _ = env.reset(seed=SEED)
    flown, actions, done = [obs], [], False
    while not done:
        actions.append(policy.act(obs))
        obs, _, term, trunc, _ = env.step(actions[-1])
        flown.append(obs)
        done = term or trunc
    flown = np.stack(flown)
    random = np.random.default_rng(28).integers(0, 256, (200, *policy.observation_shape), dtype=np.uint8)
    obs_all = np.concatenate([flown, random])
    np.save(tmp_path / "obs.npy", obs_all)
    rust(skyfollow_bin, "export", "q-values", "--policy", path, "--obs", tmp_path / "obs.npy",
         "--out", tmp_path / "q.npy")
    q_rust = np.load(tmp_path / "q.npy")
    q = policy.q_values(obs_all)
    tol = TOL_REL * float(np.abs(q_rust).max())
    assert np.abs(q - q_rust).max() <= tol
    # One observation alone (another matrix product than the batch's).
    assert policy.q_values(obs_all[3]).shape == (policy.n_actions,)
    assert np.abs(policy.q_values(obs_all[3]) - q_rust[3]).max() <= tol
    top2 = np.sort(q_rust, axis=1)[:, -2:]
    decisive = top2[:, 1] - top2[:, 0] > tol
    assert np.array_equal(policy.act(obs_all)[decisive], q_rust.argmax(axis=1)[decisive])
    assert decisive.mean() > 0.9, "too few observations decide the greedy action"

    # Rust's greedy action is the one Python flew at every step (near-ties
    # included), so Rust flies the same episode (its observations after
    # each step).
    rust_greedy = q_rust[:len(actions)].argmax(axis=1)
    assert np.array_equal(rust_greedy, actions), f"steps {np.flatnonzero(rust_greedy != actions)}"
    rust(skyfollow_bin, "export", "observations", "--policy", path, "--world", world,
         "--seed", SEED, "--steps", STEPS, "--out", tmp_path / "rust.npy")
    np.testing.assert_array_equal(np.load(tmp_path / "rust.npy"), flown[1:])


def safetensors(meta, tensors=None):
    """A safetensors file of ``meta`` and float32 ``tensors``."""
    header, data = {"__metadata__": meta}, b""
    for name, t in (tensors or {}).items():
        header[name] = {"dtype": "F32", "shape": list(t.shape), "data_offsets": [len(data), len(data) + t.nbytes]}
        data += t.astype("<f4").tobytes()
    h = json.dumps(header).encode()
    return len(h).to_bytes(8, "little") + h + data


def test_a_larger_network_computes_the_rust_q_values(skyfollow_bin, tmp_path):
    """Random weights for 3x52x60 observations and 5 actions: the trunk ends
    in 3x4 positions (1x1 at the shipped 42x42), so the flatten order, a
    swapped height and width and a frame count other than 4 would show."""
    rng = np.random.default_rng(5)
    shapes = skyfollow.Policy._param_shapes(3, 52, 60, 5)
    assert shapes["value1.weight"] == (512, 64 * 3 * 4)
    tensors = {n: rng.normal(0, 1 / np.sqrt(np.prod(s[1:]) if len(s) > 1 else 1), s).astype(np.float32)
               for n, s in shapes.items()}
    actions = [{"forward": float(i), "vertical": 0.0, "yaw_rate_deg": 0.0} for i in range(5)]
    meta = {"format": "skyfollow-d3qn-policy", "frames": "3", "height": "52", "width": "60",
            "n_actions": "5", "actions": json.dumps(actions)}
    path = tmp_path / "random.safetensors"
    path.write_bytes(safetensors(meta, tensors))
    policy = skyfollow.Policy.load(path)
    obs = rng.integers(0, 256, (50, 3, 52, 60), dtype=np.uint8)
    np.save(tmp_path / "obs.npy", obs)
    rust(skyfollow_bin, "export", "q-values", "--policy", path, "--obs", tmp_path / "obs.npy",
         "--out", tmp_path / "q.npy")
    q_rust = np.load(tmp_path / "q.npy")
    assert np.abs(policy.q_values(obs) - q_rust).max() <= TOL_REL * float(np.abs(q_rust).max())


def test_bad_files_and_observations_are_named(tmp_path):
    meta = skyfollow.Policy.load(ROOT / "models" / "simple.safetensors").metadata
    ensemble = skyfollow.Policy.load(ROOT / "models" / "follower.safetensors").metadata
    conv1 = {"conv1.weight": np.zeros((32, 4, 8, 9), np.float32)}
    for name, content, named in [
        ("missing.safetensors", safetensors(meta), "tensor 'conv1.weight' missing"),
        ("shape.safetensors", safetensors(meta, conv1), r"shape \[32, 4, 8, 9\], expected \[32, 4, 8, 8\]"),
        ("small.safetensors", safetensors({**meta, "height": "20"}), "too small"),
        ("noactions.safetensors", safetensors({k: v for k, v in meta.items() if k != "actions"}),
         "no `actions` metadata"),
        ("short.safetensors", b"abc", "not a safetensors file"),
        ("notes.safetensors", b"\x02\0\0\0\0\0\0\0{}", "not a skyfollow D3QN policy"),
        ("huge.safetensors", b"\xff" * 16, "not a safetensors file"),
        ("members.safetensors", safetensors({**ensemble, "members": "40"}), "`members` = '40'"),
        ("member.safetensors", safetensors(ensemble, conv1), "tensor 'm0.conv1.weight' missing"),
    ]:
        bad = tmp_path / name
        bad.write_bytes(content)
        with pytest.raises(ValueError, match=named) as e:
            skyfollow.Policy.load(bad)
        assert name in str(e.value)
    with pytest.raises(FileNotFoundError):
        skyfollow.Policy.load(tmp_path / "none.safetensors")
    policy = skyfollow.Policy.load(ROOT / "models" / "simple.safetensors")
    for obs in [np.zeros((4, 42, 42)), np.zeros((4, 84, 84), np.uint8), np.zeros((2, 2, 4, 42, 42), np.uint8)]:
        with pytest.raises(ValueError, match=r"expected uint8 of shape \(4, 42, 42\)"):
            policy.q_values(obs)
