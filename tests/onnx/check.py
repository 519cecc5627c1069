"""Exported ONNX models against skyfollow's own Q-values (run by run.sh).

For each policy file given: `skyfollow export onnx`, then

- `onnx.checker.check_model(model, full_check=True)` (the protobuf, the
  operators against opset 17, shape inference), IR version 8 and opset 17,
  the input `obs` [N, frames, H, W] and output `q_values` [N, actions], and
  the metadata: the action table (one entry per output), the observation
  shape, the frame stack and the SHA-256 of the policy file;
- the same observations through onnxruntime and through skyfollow itself
  (`skyfollow export q-values`: `Policy::q_values`, batch 1, u8 in): 1000
  uniformly random uint8 observations, an all-0 and an all-255 one, and the
  observations of one recorded episode in each of the embedded simulator's
  simple, hallway and a generated world flown by the policy (`skyfollow
  export observations`). The model is fed the same uint8 values as float.

Tolerance: max |Q_onnxruntime - Q_skyfollow| <= 1e-4 * Q scale, the Q scale
being max |Q_skyfollow| over all the observations of that policy; and the
greedy action equal on every observation whose top-2 gap in skyfollow's
Q-values exceeds that tolerance (the counts are printed).

Latency: onnxruntime's batch-1 `run` on one observation (median of 1000
after 50 warm-up runs, with its default threads and with 1 thread) beside
skyfollow's own batch-1 Q-values (the median over the observations above,
`export q-values`, with rayon's default threads and with
RAYON_NUM_THREADS=1, whose Q-values must be bit-identical).
"""

import argparse
import hashlib
import json
import os
import pathlib
import platform
import subprocess
import sys
import time

import numpy as np
import onnx
import onnxruntime as ort

TOL_REL = 1e-4
N_RANDOM = 1000
WORLDS = ("simple", "hallway", "generated")
EPISODE_SEED = 1000


def skyfollow(binary, *args, env=None):
    """Runs `skyfollow args`; its stdout, or exits with its stderr."""
    env = {**os.environ, **(env or {})}
    r = subprocess.run([binary, *map(str, args)], capture_output=True, text=True, env=env)
    if r.returncode != 0:
        sys.exit(f"skyfollow {' '.join(map(str, args))} failed:\n{r.stderr}")
    return r.stdout


def check_model(model, policy):
    """The structure and metadata checks; returns (frames, height, width, actions)."""
    onnx.checker.check_model(model, full_check=True)
    assert model.ir_version == 8, model.ir_version
    assert [(o.domain, o.version) for o in model.opset_import] == [("", 17)], model.opset_import
    meta = {p.key: p.value for p in model.metadata_props}
    for key in ("format", "actions", "actions_units", "observation_shape", "frame_stack",
                "input_scaling", "source_sha256", "source_file"):
        assert key in meta, f"metadata lacks {key}: {sorted(meta)}"
    assert meta["source_sha256"] == hashlib.sha256(policy.read_bytes()).hexdigest()
    assert meta["source_file"] == policy.name, meta["source_file"]
    shape = json.loads(meta["observation_shape"])
    k, h, w = shape["frames"], shape["height"], shape["width"]
    assert int(meta["frame_stack"]) == k
    actions = json.loads(meta["actions"])
    assert all(set(a) == {"forward", "vertical", "yaw_rate_deg"} for a in actions), actions
    (inp,), (out,) = model.graph.input, model.graph.output
    dims = lambda v: [d.dim_param or d.dim_value for d in v.type.tensor_type.shape.dim]
    assert (inp.name, dims(inp)) == ("obs", ["N", k, h, w]), (inp.name, dims(inp))
    assert (out.name, dims(out)) == ("q_values", ["N", len(actions)]), (out.name, dims(out))
    return k, h, w, actions


def latency_us(session, x, runs=1000, warmup=50):
    """Median and 90th percentile of one `session.run` on `x`, microseconds."""
    for _ in range(warmup):
        session.run(None, {"obs": x})
    t = []
    for _ in range(runs):
        t0 = time.perf_counter()
        session.run(None, {"obs": x})
        t.append((time.perf_counter() - t0) * 1e6)
    return float(np.median(t)), float(np.percentile(t, 90))


def session(path, threads=0):
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = threads
    return ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])


def check_policy(binary, policy, work):
    t0 = time.perf_counter()
    name = policy.stem
    onnx_path = work / f"{name}.onnx"
    skyfollow(binary, "export", "onnx", "--policy", policy, "--out", onnx_path)
    k, h, w, actions = check_model(onnx.load(str(onnx_path)), policy)

    rng = np.random.default_rng(28)
    parts = {
        "random": rng.integers(0, 256, size=(N_RANDOM, k, h, w), dtype=np.uint8),
        "extremes": np.stack([np.zeros((k, h, w), np.uint8), np.full((k, h, w), 255, np.uint8)]),
    }
    for world in WORLDS:
        path = work / f"{name}-{world}.npy"
        skyfollow(binary, "export", "observations", "--policy", policy, "--world", world,
                  "--seed", EPISODE_SEED, "--out", path)
        parts[world] = np.load(path)
    obs = np.concatenate(list(parts.values()))
    obs_path, q_path = work / f"{name}-obs.npy", work / f"{name}-q.npy"
    np.save(obs_path, obs)
    own = json.loads(skyfollow(binary, "export", "q-values", "--policy", policy,
                               "--obs", obs_path, "--out", q_path, "--json"))
    q_ref = np.load(q_path)
    # The same on one worker thread (rayon's pool), beside onnxruntime's 1 thread.
    own1 = json.loads(skyfollow(binary, "export", "q-values", "--policy", policy, "--obs", obs_path,
                                "--out", work / f"{name}-q1.npy", "--json",
                                env={"RAYON_NUM_THREADS": "1"}))
    assert np.array_equal(np.load(work / f"{name}-q1.npy"), q_ref), "Q-values depend on threads"
    assert q_ref.shape == (len(obs), len(actions)), q_ref.shape

    sess = session(onnx_path)
    x = obs.astype(np.float32)
    q_ort = np.concatenate([sess.run(None, {"obs": x[i:i + 256]})[0] for i in range(0, len(x), 256)])
    diff = np.abs(q_ort - q_ref)
    scale = float(np.abs(q_ref).max())
    tol = TOL_REL * scale
    top2 = np.sort(q_ref, axis=1)[:, -2:]
    decisive = (top2[:, 1] - top2[:, 0]) > tol
    agree = q_ort.argmax(axis=1) == q_ref.argmax(axis=1)
    lat = latency_us(sess, x[:1])
    lat1 = latency_us(session(onnx_path, threads=1), x[:1])
    r = {
        "policy": str(policy),
        "observations": len(obs),
        "by_source": {s: len(v) for s, v in parts.items()},
        "q_scale": scale,
        "max_abs_diff": float(diff.max()),
        "max_rel_diff": float(diff.max()) / scale,
        "tolerance": tol,
        "decisive": int(decisive.sum()),
        "decisive_agree": int(agree[decisive].sum()),
        "greedy_agree": int(agree.sum()),
        "onnxruntime_us": lat[0],
        "onnxruntime_us_p90": lat[1],
        "onnxruntime_1thread_us": lat1[0],
        "skyfollow_us": own["act_latency_us"],
        "skyfollow_us_p90": own["act_latency_us_p90"],
        "skyfollow_threads": own["threads"],
        "skyfollow_build": own["build"],
        "skyfollow_1thread_us": own1["act_latency_us"],
        "seconds": time.perf_counter() - t0,
    }
    ok = r["max_abs_diff"] <= tol and r["decisive_agree"] == r["decisive"]
    print(
        f"{'ok  ' if ok else 'FAIL'} {policy}: {r['observations']} observations "
        f"({', '.join(f'{s} {n}' for s, n in r['by_source'].items())}); "
        f"max |dQ| {r['max_abs_diff']:.3g} (Q scale {scale:.3g}, {r['max_rel_diff']:.2g} of it; "
        f"tolerance {tol:.3g}); greedy equal on {r['decisive_agree']}/{r['decisive']} with a "
        f"top-2 gap over the tolerance, {r['greedy_agree']}/{r['observations']} in all; batch-1 "
        f"latency: onnxruntime {lat[0]:.0f} us (1 thread {lat1[0]:.0f} us), skyfollow "
        f"{own['act_latency_us']:.0f} us ({own['build']} build, {own['threads']} threads; 1 thread "
        f"{own1['act_latency_us']:.0f} us)",
        flush=True,
    )
    return ok, r


def cpu_model():
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--bin", required=True, help="the skyfollow binary")
    p.add_argument("--work", required=True, type=pathlib.Path, help="a scratch directory")
    p.add_argument("--summary", type=pathlib.Path, help="also write the results as JSON here")
    p.add_argument("policies", nargs="+", type=pathlib.Path)
    a = p.parse_args()
    print(f"onnx {onnx.__version__}, onnxruntime {ort.__version__}, numpy {np.__version__}; "
          f"CPU {cpu_model()}, {os.cpu_count()} logical cores", flush=True)
    results = [check_policy(a.bin, pol, a.work) for pol in a.policies]
    if a.summary:
        a.summary.write_text(json.dumps(
            {"cpu": cpu_model(), "onnxruntime": ort.__version__,
             "policies": [r for _, r in results]}, indent=1) + "\n")
    failed = [r["policy"] for ok, r in results if not ok]
    if failed:
        sys.exit(f"outside the tolerance: {', '.join(failed)}")


if __name__ == "__main__":
    main()
