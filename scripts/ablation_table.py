#!/usr/bin/env python3
"""The ablation table of docs/results.md from a scripts/ablation-*.sh folder.

Reads OUT/<cell>/s<seed>/eval-1000.json (one `skyfollow eval --json` object:
20 episodes, seeds 1000..1019, 600 steps) and summary.json (training speed),
and prints a Markdown table: per cell the mean over seeds of the follow
rate, the collision rates (person / world) and the return, each with a 95%
bootstrap interval of the mean over seeds (2,000 resamples, fixed seed).
Standard library only.

    python3 scripts/ablation_table.py OUT [CELL ...]
"""
import json
import random
import sys
from pathlib import Path


def bootstrap(xs, resamples=2000, seed=0):
    """Mean of xs and the 2.5-97.5 percentile range of resampled means."""
    rng = random.Random(seed)
    n = len(xs)
    means = sorted(sum(rng.choice(xs) for _ in range(n)) / n for _ in range(resamples))
    return sum(xs) / n, means[round(0.025 * (resamples - 1))], means[round(0.975 * (resamples - 1))]


def fmt(xs):
    m, lo, hi = bootstrap(xs)
    return f"{m:.2f} [{lo:.2f}, {hi:.2f}]"


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    out = Path(sys.argv[1])
    cells = sys.argv[2:] or sorted(p.name for p in out.iterdir() if p.is_dir())
    print("| cell | seeds | follow rate [95% CI] | collisions [95% CI] | person / world | return [95% CI] | per seed (follow rate) | train wall time / run |")
    print("|---|---|---|---|---|---|---|---|")
    for cell in cells:
        runs = sorted((out / cell).glob("s*/eval-1000.json"))
        if not runs:
            continue
        ev = [json.loads(r.read_text().splitlines()[0]) for r in runs]
        walls = []
        for r in runs:
            s = json.loads((r.parent / "summary.json").read_text())
            walls.append(s["steps"] / s["steps_per_sec_this_session"])
        follow = [e["follow_rate"] for e in ev]
        coll = [e["collision_rate"] for e in ev]
        person = sum(e["person_collision_rate"] for e in ev) / len(ev)
        world = sum(e["world_collision_rate"] for e in ev) / len(ev)
        ret = [e["mean_return"] for e in ev]
        per_seed = ", ".join(f"{f:.2f}" for f in follow)
        print(f"| {cell} | {len(ev)} | {fmt(follow)} | {fmt(coll)} | {person:.2f} / {world:.2f} | {fmt(ret)} | {per_seed} | {sum(walls) / len(walls):.0f} s |")


if __name__ == "__main__":
    main()
