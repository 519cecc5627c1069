#!/usr/bin/env python3
"""Measures the status page's figures on this CPU and rewrites its tables.

    python3 scripts/bench_all.py [--torch-python PY] [--env-python PY]
                                 [--rounds 5] [--out docs/status/cpus]
    python3 scripts/bench_all.py --render-only

Runs, with the release binary (`cargo build --release -p skyfollow` first;
`SKYFOLLOW` names another):
- `skyfollow bench sim` at 84x84 in the hallway and Simple, on the default
  SIMD path and on each narrower one this CPU can run (the fallbacks);
- `skyfollow bench train` (batch 32, 4x84x84, the default learner) on 1 and
  2 threads, `--rounds` times each: updates/s, its roofline (GFLOP/s and the
  share of the path's peak) and the batch-1 act latency;
- with `--torch-python`, `bench/pytorch_d3qn.py` alternating with it, round
  by round (the order flips every round), and the median of the pairwise
  ratios (bench/README.md: only ratios of back-to-back runs mean anything);
- with `--env-python` (a Python with the skyfollow package installed),
  python/bench.py: the Rust vector env's env-steps/s.

Writes one JSON per CPU model and widest SIMD to `--out` (the model, its relevant flags, the
date, the load average before and after, every raw result), then renders
every JSON there into docs/status.md between the `bench-all` markers: a
column per CPU, so figures from different CPUs sit side by side and are
never mixed in one cell. Medians; the raw values are in the JSON.
"""

import argparse
import datetime
import json
import os
import re
import statistics
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
STATUS = os.path.join(ROOT, "docs", "status.md")
BEGIN = "<!-- bench-all:begin (scripts/bench_all.py writes this section) -->"
END = "<!-- bench-all:end -->"
FLAGS = ["avx2", "fma", "avx512f", "avx512bw", "avx512_bf16", "amx_bf16", "amx_tile"]


def cpu():
    """The CPU's model name, its flags of interest and its core count."""
    model, flags = "unknown", set()
    with open("/proc/cpuinfo") as f:
        for line in f:
            if line.startswith("model name") and model == "unknown":
                model = line.split(":", 1)[1].strip()
            elif line.startswith("flags") and not flags:
                flags = set(line.split(":", 1)[1].split())
    return {"model": model, "flags": [f for f in FLAGS if f in flags], "cores": os.cpu_count()}


def slug(c):
    """The JSON's name: the model and its widest SIMD, since one model name
    ("AMD EPYC") covers machines with and without AVX-512."""
    model = re.sub(r"[^a-z0-9]+", "-", c["model"].lower()).strip("-") or "cpu"
    widest = next((w for w, f in (("amx", "amx_tile"), ("avx512", "avx512f"), ("avx2", "avx2"))
                   if f in c["flags"]), "baseline")
    return f"{model}-{widest}"


def run_json(cmd, env=None):
    """Runs `cmd` and parses the last line of its stdout as JSON."""
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, env=env).stdout
    return json.loads(out.strip().splitlines()[-1])


def measure(args):
    sky = os.environ.get("SKYFOLLOW", os.path.join(ROOT, "target", "release", "skyfollow"))
    if not os.access(sky, os.X_OK):
        sys.exit(f"error: no binary at {sky}: run `cargo build --release -p skyfollow` first (or set SKYFOLLOW)")
    c = cpu()
    load0 = os.getloadavg()[0]
    res = {"cpu": c, "date": datetime.date.today().isoformat(), "load_before": load0}
    one = dict(os.environ, RAYON_NUM_THREADS="1")
    paths = ["auto"] + [p for p, f in (("avx2", "avx2"), ("baseline", None)) if f is None or f in c["flags"]]
    sims = {}
    for world in ("hallway", "simple"):
        for simd in paths:
            runs = [
                run_json([sky, "bench", "sim", "--world", world, "--simd", simd, "--json"], env=one)
                for _ in range(3)
            ]
            sims[f"{world}/{simd}"] = runs
            print(f"sim {world} {simd}: {[round(r['steps_per_sec']) for r in runs]}", file=sys.stderr)
    res["sim"] = sims
    train = {}
    steps = str(args.steps)
    for threads in (1, 2):
        rows, torch = [], []
        for r in range(args.rounds):
            sky_cmd = [sky, "bench", "train", "--json", "--steps", steps, "--threads", str(threads)]
            torch_cmd = None
            if args.torch_python:
                torch_cmd = [args.torch_python, os.path.join(ROOT, "bench", "pytorch_d3qn.py"),
                             "--json", "--steps", steps, "--threads", str(threads)]
            order = [sky_cmd, torch_cmd] if r % 2 == 0 else [torch_cmd, sky_cmd]
            for cmd in order:
                if cmd is None:
                    continue
                (rows if cmd is sky_cmd else torch).append(run_json(cmd))
            print(f"train {threads} thread(s), round {r + 1}: {rows[-1]['updates_per_sec']:.1f} updates/s"
                  + (f", pytorch {torch[-1]['updates_per_sec']:.1f}" if torch else ""), file=sys.stderr)
        train[str(threads)] = {"skyfollow": rows, "pytorch": torch}
    res["train"] = train
    if args.env_python:
        res["vector_env"] = run_json([args.env_python, os.path.join(ROOT, "python", "bench.py"), "--json"])
    res["load_after"] = os.getloadavg()[0]
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, slug(c) + ".json")
    with open(path, "w") as f:
        json.dump(res, f, indent=1)
    print(f"wrote {path}", file=sys.stderr)


def med(xs):
    return statistics.median(xs) if xs else None


def render(out_dir):
    files = sorted(f for f in os.listdir(out_dir) if f.endswith(".json")) if os.path.isdir(out_dir) else []
    runs = [json.load(open(os.path.join(out_dir, f))) for f in files]
    if not runs:
        sys.exit(f"error: no measurements in {out_dir}: run scripts/bench_all.py first")
    head = "| | " + " | ".join(f"{r['cpu']['model']} ({', '.join(r['cpu']['flags'])}; {r['cpu']['cores']} cores), {r['date']}" for r in runs) + " |"
    sep = "|---" * (len(runs) + 1) + "|"
    lines = [BEGIN, "", "Measured by `python3 scripts/bench_all.py` (medians; raw values in",
             "`docs/status/cpus/*.json`, with the load average before and after each run).", "", head, sep]

    def row(name, f):
        cells = []
        for r in runs:
            try:
                v = f(r)
            except (KeyError, IndexError, TypeError, statistics.StatisticsError):
                v = None
            cells.append("-" if v is None else v)
        lines.append(f"| {name} | " + " | ".join(cells) + " |")

    for key in ("hallway/auto", "hallway/avx2", "hallway/baseline", "simple/auto"):
        row(f"simulator steps/s, {key.replace('/', ', ')} path (1 core, 84x84)",
            lambda r, k=key: f"{med([x['steps_per_sec'] for x in r['sim'][k]]):,.0f} ({r['sim'][k][0]['simd']})")
    for t in ("1", "2"):
        sky = lambda r, t=t: r["train"][t]["skyfollow"]
        row(f"D3QN updates/s, {t} thread(s) (batch 32, 4x84x84)",
            lambda r, s=sky: f"{med([x['updates_per_sec'] for x in s(r)]):.1f} ({s(r)[0]['conv']})")
        row(f"  GFLOP/s and share of the {t}-core peak",
            lambda r, s=sky: f"{med([x['gflops'] for x in s(r)]):.1f}, {100 * med([x['peak_share'] for x in s(r)]):.0f}% of {s(r)[0]['peak']['gflops']:.0f} ({s(r)[0]['peak']['path']})")
        row(f"  PyTorch updates/s, {t} thread(s)",
            lambda r, t=t: f"{med([x['updates_per_sec'] for x in r['train'][t]['pytorch']]):.1f}" if r["train"][t]["pytorch"] else None)
        row(f"  skyfollow / PyTorch, median of pairs",
            lambda r, t=t: f"{med([s['updates_per_sec'] / p['updates_per_sec'] for s, p in zip(r['train'][t]['skyfollow'], r['train'][t]['pytorch'])]):.2f}x" if r["train"][t]["pytorch"] else None)
        row(f"  act latency, batch 1 (us), {t} thread(s)",
            lambda r, s=sky: f"{med([x['act_latency_us'] for x in s(r)]):.0f}")
    def vector(r):
        rows = r.get("vector_env", {}).get("rows", [])
        best = max(rows, key=lambda x: x["rust_vector"], default=None)
        if best is None:
            return None
        return (f"{best['rust_vector']:,.0f} ({best['num_envs']} envs, {best['threads']} threads; "
                f"gymnasium's SyncVectorEnv {best['sync_vector']:,.0f})")
    row("vector env, env-steps/s (Rust vector env, best size)", vector)
    row("load average before / after", lambda r: f"{r['load_before']:.1f} / {r['load_after']:.1f}")
    lines += ["", END]
    text = open(STATUS).read()
    block = "\n".join(lines)
    if BEGIN in text and END in text:
        text = text[: text.index(BEGIN)] + block + text[text.index(END) + len(END):]
    else:
        text = text.rstrip("\n") + "\n\n## Per CPU (`scripts/bench_all.py`)\n\n" + block + "\n"
    open(STATUS, "w").write(text)
    print(f"rendered {len(runs)} CPU(s) into {STATUS}", file=sys.stderr)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--torch-python", help="a Python with torch: bench/pytorch_d3qn.py alternates with skyfollow")
    p.add_argument("--env-python", help="a Python with the skyfollow package: python/bench.py")
    p.add_argument("--rounds", type=int, default=5, help="bench train runs per thread count (default 5)")
    p.add_argument("--steps", type=int, default=100, help="timed updates per bench train run (default 100)")
    p.add_argument("--out", default=os.path.join(ROOT, "docs", "status", "cpus"), help="where the per-CPU JSON goes")
    p.add_argument("--render-only", action="store_true", help="only rewrite docs/status.md from the JSON there")
    a = p.parse_args()
    if a.rounds < 1 or a.steps < 1:
        sys.exit(f"error: --rounds {a.rounds} --steps {a.steps}: expected both at least 1")
    if not a.render_only:
        measure(a)
    render(a.out)


if __name__ == "__main__":
    main()
