"""`skyfollow compare` with its training runs spread over a Ray cluster.

    pip install ray
    python examples/ray_compare.py --address 10.77.0.1:6379 --bin /opt/skyfollow \\
        --config configs/small.toml --explore epsilon,adaptive-epsilon --seeds 3 \\
        --out /shared/cmp

The grid is `skyfollow compare`'s: every strategy of `--explore` times seeds
`--first-seed`..`--first-seed + --seeds - 1`, run `STRATEGY-sSEED` in
`OUT/runs/`. Each run is one Ray task (`num_cpus=--threads-per-run`, 1 by
default) that calls `skyfollow train --explore STRATEGY --seed SEED
--run-dir OUT/runs/STRATEGY-sSEED` with the task options given here, with
`RAYON_NUM_THREADS` set to the same count, so Ray's CPU accounting matches
what the run uses. Resumable like `compare`: a run whose `summary.json`
exists is kept (no task), one with a checkpoint continues with `train
--resume`, one started but never checkpointed starts over; run the same
command again after an interruption.

When every run has finished, the driver calls `skyfollow compare` itself
with the same grid and options: it finds every run finished and only writes
the outputs (`curves*.png/.svg`, `summary.csv`, `compare.md`, the table on
stdout), the same summary as a `compare` that trained them itself.

Every node must see `--bin`, the config and world files and `--out` at the
same paths (one machine, or a shared file system such as NFS); the driver
makes the paths absolute. Tasks are spread over the nodes (Ray's SPREAD
scheduling; `--scheduling default` packs them as Ray would). Prints one JSON
line per run as tasks finish (the node it ran on: IP, node id, host; its
wall time; its final greedy evaluation from `summary.json`: follow rate,
mean return, collision rate), then one with the runs per node and the
tasks' wall time (`wall_s`; `setup_s` before them), and after `compare` one
with its exit status and the whole command's wall time (`total_wall_s`).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import socket
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path


def _interrupt_when_parent_dies():
    """In the child, before exec: SIGINT when the Ray worker that started it
    dies (Linux `PR_SET_PDEATHSIG`), so a cancelled task or a stopped driver
    leaves no orphan training: `skyfollow train` takes SIGINT as Ctrl-C,
    writes a checkpoint and exits, and the next run resumes from it."""
    import ctypes
    import signal

    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGINT), 0, 0, 0)  # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):
        pass  # not Linux: no such guard


def final_eval(run: Path) -> dict:
    """The run's final greedy evaluation (`summary.json`), {} if unfinished."""
    try:
        ev = json.loads((run / "summary.json").read_text())["final_eval"]
    except (OSError, ValueError, KeyError):
        return {}
    return {"eval_" + k: ev[k] for k in ("follow_rate", "mean_return", "collision_rate", "episodes") if k in ev}


def train_run(bin_path: str, task_args: list[str], strategy: str, seed: int, steps: int | None,
              run_dir: str, threads: int) -> dict:
    """One `skyfollow train` (or `--resume`) in a Ray task; its output goes to OUT/logs/."""
    import ray

    run = Path(run_dir)
    log = run.parent.parent / "logs" / f"{run.name}.log"
    log.parent.mkdir(parents=True, exist_ok=True)
    if (run / "summary.json").exists():
        action, cmd = "kept", None
    elif (run / "checkpoints" / "latest").exists():
        action, cmd = "resumed", [bin_path, "train", "--resume", str(run)]
    else:
        if run.exists():  # started, never checkpointed: nothing to keep (as compare does)
            shutil.rmtree(run)
        action = "trained"
        cmd = [bin_path, "train", *task_args, "--explore", strategy, "--seed", str(seed), "--run-dir", str(run)]
        if steps is not None:
            cmd += ["--steps", str(steps)]
    start = time.time()
    rc = 0
    if cmd:
        env = dict(os.environ, RAYON_NUM_THREADS=str(threads))
        with open(log, "a") as f:
            f.write(f"$ {' '.join(cmd)}\n")
            f.flush()
            rc = subprocess.run(cmd, env=env, stdout=f, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                preexec_fn=_interrupt_when_parent_dies if sys.platform == "linux" else None).returncode
    return {
        "run": run.name, "strategy": strategy, "seed": seed, "action": action, "returncode": rc,
        "finished": (run / "summary.json").exists(), "wall_s": round(time.time() - start, 1),
        "node_ip": ray.util.get_node_ip_address(), "node_id": ray.get_runtime_context().get_node_id()[:12],
        "host": socket.gethostname(), "pid": os.getpid(), "log": str(log), **final_eval(run),
    }


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    # `skyfollow compare`'s grid and task options, passed on to `train` and `compare`
    p.add_argument("--config", action="append", default=[], metavar="FILE", help="run config (repeatable, layered)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config key (repeatable)")
    p.add_argument("--world", help="world name or file")
    p.add_argument("--world-seeds", metavar="A..B", help="generated worlds' seeds (with --world generated)")
    p.add_argument("--detector")
    p.add_argument("--backend")
    p.add_argument("--airsim-addr")
    p.add_argument("--explore", default="epsilon,adaptive-epsilon,convergence", help="comma-separated strategies")
    p.add_argument("--seeds", type=int, default=5, help="seeds per strategy")
    p.add_argument("--first-seed", type=int, default=1)
    p.add_argument("--steps", type=int, help="steps per run (train.total_steps)")
    p.add_argument("--out", required=True, help="output folder (runs under OUT/runs/), on a file system every node sees")
    p.add_argument("--window", type=int, help="compare's moving-average window")
    p.add_argument("--threshold", type=float, help="compare's steps-to-threshold return")
    # Ray
    p.add_argument("--address", default=None, help="Ray cluster address (default: RAY_ADDRESS, else a local Ray)")
    p.add_argument("--bin", default=shutil.which("skyfollow"), help="the skyfollow binary, same path on every node "
                   "(default: skyfollow on PATH)")
    p.add_argument("--threads-per-run", type=int, default=1, help="CPUs Ray reserves per run = its RAYON_NUM_THREADS")
    p.add_argument("--max-retries", type=int, default=1, help="Ray retries of a run whose worker died (node lost)")
    p.add_argument("--scheduling", choices=["spread", "default"], default="spread",
                   help="Ray's placement of the runs: spread over the nodes, or Ray's default (packs a node first)")
    a = p.parse_args()
    t0 = time.time()
    if not a.bin:
        p.error("--bin: no skyfollow on PATH")
    if a.seeds < 1:
        p.error("--seeds: expected at least 1")

    bin_path = os.path.abspath(a.bin)
    out = Path(a.out).resolve()
    strategies = [s.strip() for s in a.explore.split(",") if s.strip()]
    seeds = [a.first_seed + i for i in range(a.seeds)]

    def path_if_file(v):  # worlds may be names (hallway) or files
        return os.path.abspath(v) if os.path.exists(v) else v

    task_args: list[str] = []
    for c in a.config:
        task_args += ["--config", os.path.abspath(c)]
    for s in a.set:
        task_args += ["--set", s]
    if a.world:
        task_args += ["--world", path_if_file(a.world)]
    for flag, v in (("--world-seeds", a.world_seeds), ("--detector", a.detector),
                    ("--backend", a.backend), ("--airsim-addr", a.airsim_addr)):
        if v is not None:
            task_args += [flag, v]
    compare_cmd = [bin_path, "compare", *task_args, "--explore", ",".join(strategies), "--seeds", str(a.seeds),
                   "--first-seed", str(a.first_seed), "--out", str(out)]
    if a.steps is not None:
        compare_cmd += ["--steps", str(a.steps)]
    if a.window is not None:
        compare_cmd += ["--window", str(a.window)]
    if a.threshold is not None:
        compare_cmd += ["--threshold", str(a.threshold)]

    # Fail here, not in N tasks: the options must be ones `train` accepts.
    check = subprocess.run([bin_path, "train", *task_args, "--help"], capture_output=True, text=True)
    if check.returncode:
        sys.exit(f"{bin_path} train rejects these options:\n{check.stderr}")

    import ray

    ray.init(address=a.address, logging_level="warning", log_to_driver=False,
             **({} if a.address or os.environ.get("RAY_ADDRESS") else {"include_dashboard": False}))
    print(json.dumps({"cluster_nodes": sorted(n["NodeManagerAddress"] for n in ray.nodes() if n["Alive"]),
                      "cpus": ray.cluster_resources().get("CPU")}), flush=True)
    task = ray.remote(train_run).options(
        num_cpus=a.threads_per_run, max_retries=a.max_retries,
        scheduling_strategy="SPREAD" if a.scheduling == "spread" else "DEFAULT")

    start = time.time()
    (out / "runs").mkdir(parents=True, exist_ok=True)
    pending, results = {}, []
    for strategy in strategies:
        for seed in seeds:
            run_dir = out / "runs" / f"{strategy}-s{seed}"
            if (run_dir / "summary.json").exists():
                r = {"run": run_dir.name, "strategy": strategy, "seed": seed, "action": "kept", "finished": True,
                     **final_eval(run_dir)}
                print(json.dumps(r), flush=True)
                results.append(r)
                continue
            ref = task.remote(bin_path, task_args, strategy, seed, a.steps, str(run_dir), a.threads_per_run)
            pending[ref] = run_dir.name
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        name = pending.pop(done[0])
        try:
            r = ray.get(done[0])
        except Exception as e:  # the task's worker or node died past its retries
            r = {"run": name, "action": "failed", "finished": False, "error": f"{type(e).__name__}: {e}"}
        print(json.dumps(r), flush=True)
        results.append(r)
    ray.shutdown()

    ran = [r for r in results if r["action"] != "kept"]
    print(json.dumps({"runs": len(results), "ran": len(ran), "wall_s": round(time.time() - start, 1),
                      "setup_s": round(start - t0, 1),
                      "runs_per_node": dict(Counter(r.get("node_ip") for r in ran))}), flush=True)
    failed = [r for r in results if not r["finished"]]
    if failed:
        # Not `compare` now: it would train the missing runs itself, here.
        sys.exit(f"{len(failed)} run(s) unfinished ({', '.join(r['run'] for r in failed)}); "
                 "see their logs in OUT/logs/, then run the same command again")
    # Every run has its summary.json, so `compare` trains nothing: it reads
    # the runs and writes the curves, summary.csv and compare.md.
    rc = subprocess.run(compare_cmd, env=dict(os.environ, RAYON_NUM_THREADS="1")).returncode
    print(json.dumps({"compare_returncode": rc, "total_wall_s": round(time.time() - t0, 1)}), flush=True)
    sys.exit(rc)


if __name__ == "__main__":
    main()
