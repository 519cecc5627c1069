"""``Policy``: a trained skyfollow follower (``skyfollow train``'s
``*.safetensors``, the files in ``models/``) evaluated with numpy.

The network is the D3QN of ``crates/agent/src/qnet.rs``: three valid
convolutions (8x8/4, 4x4/2, 3x3/1, 32/64/64 channels, ReLU), flattened in
NCHW order, then a value and an advantage stream (512 hidden, ReLU) and
``Q = V + (A - mean(A))``. The input is the env's uint8 observation divided
by 255, as the Rust policy divides it. Written in numpy rather than bound
from the Rust crate so that the extension keeps depending on the simulator
and the task only (no candle); ``tests/test_policy.py`` holds its Q-values
to ``skyfollow export q-values`` (the Rust policy) and its episodes to the
Rust CLI's. See docs/python.md and docs/deploy.md.
"""

from __future__ import annotations

import hashlib
import json
import os
import struct
from typing import Any

import numpy as np

#: The policy file's ``format`` metadata (``POLICY_FORMAT`` in crates/agent).
FORMAT = "skyfollow-d3qn-policy"
#: A packed ensemble's (``skyfollow pack``, ``crates/agent/src/ensemble.rs``):
#: ``members`` networks under the tensor prefixes ``m0.``, ``m1.``, ...,
#: flown as the mean of their Q-values.
ENSEMBLE_FORMAT = "skyfollow-d3qn-ensemble"
#: The most members an ensemble file may hold (``ensemble::MAX_MEMBERS``).
MAX_MEMBERS = 32
#: ``(out_channels, kernel, stride)`` of each convolution (``qnet::CONV_LAYERS``).
CONV_LAYERS = ((32, 8, 4), (64, 4, 2), (64, 3, 1))
#: Width of each stream's hidden layer (``qnet::HIDDEN``).
HIDDEN = 512


def _dense(x: np.ndarray, w: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``x @ w.T + b`` (``w`` ``[out, in]``, PyTorch's layout) by einsum's
    own loop rather than BLAS: at a policy's sizes the BLAS of numpy's
    wheels (OpenBLAS) wakes threads for the first convolution, which on a
    busy machine costs far more than the product (a batch-1 ``act`` of 58
    ms against einsum's 0.47 ms at load 10, docs/python.md)."""
    return np.einsum("nk,ok->no", x, w) + b


def _conv(x: np.ndarray, w: np.ndarray, b: np.ndarray, stride: int) -> np.ndarray:
    """Valid convolution, ``x`` ``[N, C, H, W]``, ``w`` ``[O, C, K, K]``, as
    one matrix product: each output position's window ``[C, K, K]`` a row."""
    n, c = x.shape[:2]
    o, _, k, _ = w.shape
    win = np.lib.stride_tricks.sliding_window_view(x, (k, k), axis=(2, 3))[:, :, ::stride, ::stride]
    oh, ow = win.shape[2:4]
    cols = win.transpose(0, 2, 3, 1, 4, 5).reshape(n * oh * ow, c * k * k)
    y = _dense(cols, w.reshape(o, -1), b)  # [N * OH * OW, O]
    return y.reshape(n, oh, ow, o).transpose(0, 3, 1, 2)


def _read_safetensors(path: str) -> tuple[dict[str, str], dict[str, np.ndarray]]:
    """The metadata and the f32 tensors of a safetensors file (an 8-byte
    little-endian header length, a JSON header, then the data)."""
    with open(path, "rb") as f:
        data = f.read()
    bad = f"{path}: not a safetensors file"
    if len(data) < 8:
        raise ValueError(f"{bad} (only {len(data)} bytes)")
    (n,) = struct.unpack("<Q", data[:8])
    if n > len(data) - 8:
        raise ValueError(f"{bad} (a header of {n} bytes in a file of {len(data)})")
    try:
        header = json.loads(data[8:8 + n])
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"{bad} (its header is not JSON: {e})") from None
    if not isinstance(header, dict):
        raise ValueError(f"{bad} (its header is not a JSON object)")
    meta = header.pop("__metadata__", None) or {}
    body = memoryview(data)[8 + n:]
    tensors = {}
    for name, t in header.items():
        try:
            dtype, shape, (start, end) = t["dtype"], [int(d) for d in t["shape"]], t["data_offsets"]
        except (TypeError, KeyError, ValueError):
            raise ValueError(f"{path}: tensor {name!r} has no dtype, shape and data_offsets") from None
        if dtype != "F32":
            raise ValueError(f"{path}: tensor {name!r} is {dtype}, expected F32")
        if not 0 <= start <= end <= len(body) or end - start != 4 * int(np.prod(shape)):
            raise ValueError(f"{path}: tensor {name!r} of shape {shape} has data {start}..{end} "
                             f"({len(body)} data bytes in the file)")
        tensors[name] = np.frombuffer(body[start:end], dtype="<f4").reshape(shape).astype(np.float32)
    return meta, tensors


class Policy:
    """A trained policy file, ready to fly the env's observations.

    ``Policy.load(path)`` reads and checks the file; ``q_values(obs)`` and
    ``act(obs)`` take one observation ``(k, H, W)`` or a batch
    ``(N, k, H, W)``, uint8, as the env returns them. The env must give the
    observations the policy was trained on: ``env_overrides()`` is the config
    that does (the file's frame stack, image size and action table, what
    ``skyfollow eval --policy`` fits the task to)::

        policy = skyfollow.Policy.load("models/hallway.safetensors")
        env = gymnasium.make("skyfollow/Hallway-v0", overrides=policy.env_overrides())
        obs, _ = env.reset(seed=1000)
        obs, reward, terminated, truncated, info = env.step(policy.act(obs))
    """

    def __init__(self, path: str, metadata: dict[str, str], members: list[dict[str, np.ndarray]]):
        self.path = path
        self.metadata = metadata
        #: Each network's tensors: one, or a packed ensemble's members.
        self._members = members
        #: ``(frames, height, width)`` of one observation.
        self.observation_shape = tuple(int(metadata[k]) for k in ("frames", "height", "width"))
        #: The action table: ``(forward m/s, vertical m/s NED, yaw rate deg/s)``
        #: per output, as the env's ``actions``.
        self.actions = [(a["forward"], a["vertical"], a["yaw_rate_deg"])
                        for a in json.loads(metadata["actions"])]
        self.n_actions = len(self.actions)

    @classmethod
    def load(cls, path: str | os.PathLike) -> "Policy":
        """Reads a policy file; a ``ValueError`` naming the file and what was
        expected if it is not a skyfollow policy (``OSError`` if unreadable)."""
        path = os.fspath(path)
        meta, tensors = _read_safetensors(path)
        if meta.get("format") == FORMAT:
            prefixes = [""]
        elif meta.get("format") == ENSEMBLE_FORMAT:
            m = meta.get("members", "missing")
            if not (m.isdigit() and 2 <= int(m) <= MAX_MEMBERS):
                raise ValueError(f"{path}: metadata `members` = {m!r}, expected a count from 2 "
                                 f"to {MAX_MEMBERS}")
            prefixes = [f"m{i}." for i in range(int(m))]
        else:
            raise ValueError(f"{path}: not a skyfollow D3QN policy "
                             f"(format {meta.get('format')!r}, expected {FORMAT!r} or "
                             f"{ENSEMBLE_FORMAT!r})")
        try:
            k, h, w, n = (int(meta[key]) for key in ("frames", "height", "width", "n_actions"))
        except (KeyError, ValueError):
            raise ValueError(f"{path}: metadata frames/height/width/n_actions "
                             f"{[meta.get(key) for key in ('frames', 'height', 'width', 'n_actions')]}: "
                             "expected four counts") from None
        if "actions" not in meta:
            raise ValueError(f"{path}: no `actions` metadata (the action table): expected a "
                             "policy file written by `skyfollow train`")
        try:
            actions = json.loads(meta["actions"])
            if len(actions) != n or not all(set(a) == {"forward", "vertical", "yaw_rate_deg"}
                                            for a in actions):
                raise ValueError
        except (ValueError, TypeError):
            raise ValueError(f"{path}: metadata `actions` is not a table of {n} "
                             "{forward, vertical, yaw_rate_deg} entries") from None
        want = cls._param_shapes(k, h, w, n)
        if want is None:
            raise ValueError(f"{path}: observations {k}x{h}x{w} are too small for the network "
                             "(expected at least 36x36)")
        for name, shape in ((p + n, s) for p in prefixes for n, s in want.items()):
            if name not in tensors:
                raise ValueError(f"{path}: tensor {name!r} missing")
            if tensors[name].shape != shape:
                raise ValueError(f"{path}: tensor {name!r} has shape {list(tensors[name].shape)}, "
                                 f"expected {list(shape)}")
        return cls(path, meta, [{n: tensors[p + n] for n in want} for p in prefixes])

    @staticmethod
    def _param_shapes(k: int, h: int, w: int, n: int) -> dict[str, tuple] | None:
        """Each tensor's shape for ``k x h x w`` observations and ``n`` actions."""
        shapes, c = {}, k
        for i, (o, size, stride) in enumerate(CONV_LAYERS, 1):
            h, w = (h - size) // stride + 1, (w - size) // stride + 1
            if h < 1 or w < 1:
                return None
            shapes[f"conv{i}.weight"], shapes[f"conv{i}.bias"] = (o, c, size, size), (o,)
            c = o
        flat = c * h * w
        for stream, out in (("value", 1), ("adv", n)):
            shapes[f"{stream}1.weight"], shapes[f"{stream}1.bias"] = (HIDDEN, flat), (HIDDEN,)
            shapes[f"{stream}2.weight"], shapes[f"{stream}2.bias"] = (out, HIDDEN), (out,)
        return shapes

    def env_overrides(self) -> dict[str, Any]:
        """Config overrides that make the env's observations and actions the
        ones this policy was trained on: the frame stack, the camera and
        observation size, and the action table (``skyfollow eval
        --policy``'s fit). Pass as ``overrides=`` to ``gymnasium.make``."""
        k, h, w = self.observation_shape
        return {
            "task.observation.stack": k,
            "task.observation.height": h,
            "task.observation.width": w,
            "sim.height": h,
            "sim.width": w,
            "task.actions": json.loads(self.metadata["actions"]),
            "task.observation.proprio": self.metadata.get("proprio") == "true",
            "task.observation.scan": self.metadata.get("scan") == "true",
            "task.observation.target": self.metadata.get("target") == "true",
        }

    def sha256(self) -> str:
        """Hex SHA-256 of the policy file (an exported ONNX model's ``source_sha256``)."""
        with open(self.path, "rb") as f:
            return hashlib.sha256(f.read()).hexdigest()

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """float32 Q-values: ``(n_actions,)`` for one observation, ``(N,
        n_actions)`` for a batch; a packed ensemble's are its members' mean."""
        x, single = self._input(obs)
        q = self._d3qn(self._members[0], x)
        for p in self._members[1:]:
            q = q + self._d3qn(p, x)
        q = (q / np.float32(len(self._members))).astype(np.float32)
        return q[0] if single else q

    @staticmethod
    def _d3qn(p: dict[str, np.ndarray], x: np.ndarray) -> np.ndarray:
        """One network's Q-values of the scaled input ``x`` ``[N, k, H, W]``."""
        for i, (_, _, stride) in enumerate(CONV_LAYERS, 1):
            x = np.maximum(_conv(x, p[f"conv{i}.weight"], p[f"conv{i}.bias"], stride), 0)
        x = x.reshape(len(x), -1)

        def stream(name):
            h = np.maximum(_dense(x, p[f"{name}1.weight"], p[f"{name}1.bias"]), 0)
            return _dense(h, p[f"{name}2.weight"], p[f"{name}2.bias"])

        a = stream("adv")
        return (stream("value") + (a - a.mean(axis=1, keepdims=True))).astype(np.float32)

    def act(self, obs: np.ndarray) -> int | np.ndarray:
        """The greedy action (an int; int64 array for a batch)."""
        q = self.q_values(obs)
        return int(q.argmax()) if q.ndim == 1 else q.argmax(axis=1)

    def _input(self, obs: Any) -> tuple[np.ndarray, bool]:
        """The observation(s) as float32 ``[N, k, H, W]`` in 0..1, and
        whether a single one was given."""
        obs = np.asarray(obs)
        shape = self.observation_shape
        if obs.dtype != np.uint8 or obs.shape[-3:] != shape or obs.ndim not in (3, 4):
            raise ValueError(
                f"obs: {obs.dtype} array of shape {obs.shape}: expected uint8 of shape {shape} or "
                f"(N, {', '.join(map(str, shape))}), the observations {self.path} was trained on "
                "(make the env with overrides=policy.env_overrides())"
            )
        single = obs.ndim == 3
        x = obs[None] if single else obs
        return x.astype(np.float32) / np.float32(255), single

    def __repr__(self) -> str:
        k, h, w = self.observation_shape
        members = f", {len(self._members)} members" if len(self._members) > 1 else ""
        return f"Policy({self.path!r}, {k}x{h}x{w}, {self.n_actions} actions{members})"
