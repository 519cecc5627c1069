"""Env-steps per second of the Rust vector env against Gymnasium's
SyncVectorEnv over the single env (both over the same Rust env).

    python bench.py [--seconds 5] [--sizes 1,8,32] [--world hallway] [--json]

An env-step is one sub-env's step (0.25 s of simulated flight at 100 Hz
physics, depth + segmentation rendered, ground-truth detection, reward);
actions are uniform random, drawn before timing; autoresets count as steps.
"""

import argparse
import json
import os
import sys
import time

# `python python/bench.py` puts python/ first on the path, and its skyfollow/
# source folder (no compiled module) would shadow the installed package.
_here = os.path.dirname(os.path.abspath(__file__))
sys.path = [p for p in sys.path if os.path.abspath(p or os.curdir) != _here]

import gymnasium
import numpy as np

import skyfollow  # noqa: F401  (registers the ids)


def rate(envs, n, seconds, rng):
    actions = rng.integers(0, envs.single_action_space.n, size=(1024, n))
    envs.reset(seed=0)
    for t in range(20):  # warm up: caches, the pool's threads
        envs.step(actions[t])
    steps, t, start = 0, 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        envs.step(actions[t % 1024])
        steps, t = steps + n, t + 1
    envs.close()
    return steps / elapsed


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seconds", type=float, default=5.0, help="timed seconds per measurement")
    p.add_argument("--sizes", default="1,8,32", help="numbers of envs, comma-separated")
    p.add_argument("--world", default="hallway", choices=["hallway", "simple"])
    p.add_argument("--threads", type=int, default=None, help="pool threads (default: all cores)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    a = p.parse_args()
    env_id = f"skyfollow/{a.world.capitalize()}-v0"
    rng = np.random.default_rng(0)
    load_before = os.getloadavg()
    rows = []
    for n in [int(s) for s in a.sizes.split(",")]:
        rust = gymnasium.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point",
                                  num_threads=a.threads)
        threads = rust.unwrapped.num_threads
        r = rate(rust, n, a.seconds, rng)
        sync = gymnasium.make_vec(env_id, num_envs=n, vectorization_mode="sync")
        s = rate(sync, n, a.seconds, rng)
        rows.append({"num_envs": n, "threads": threads, "rust_vector": r, "sync_vector": s})
    if a.json:
        print(json.dumps({"world": a.world, "cores": os.cpu_count(), "load_avg_before": load_before,
                          "load_avg_after": os.getloadavg(), "rows": rows}))
        return
    load = lambda avg: " ".join(f"{x:.2f}" for x in avg)  # noqa: E731
    print(f"{a.world}, 84x84x4, {os.cpu_count()} cores, load average (1, 5, 15 min) before: "
          f"{load(load_before)}, after: {load(os.getloadavg())}")
    print(f"{'envs':>5} {'threads':>7} {'Rust vector env-steps/s':>24} {'SyncVectorEnv':>14} {'ratio':>6}")
    for r in rows:
        print(f"{r['num_envs']:>5} {r['threads']:>7} {r['rust_vector']:>24,.0f} {r['sync_vector']:>14,.0f}"
              f" {r['rust_vector'] / r['sync_vector']:>6.2f}")


if __name__ == "__main__":
    main()
