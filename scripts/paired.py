#!/usr/bin/env python3
"""Paired table of policies from `skyfollow eval --per-world FILE` CSVs.

Each row of the CSVs is one episode of one policy; the policies of one
eval ran on the same worlds and episode seeds. Prints, per policy (overall
and per layout): the follow rate with a world-level bootstrap 95% interval
(worlds resampled with replacement, 10,000 draws, seed 0, the same draws for
every policy, so the paired difference to a reference policy gets one too),
and the collision rate with a Wilson 95% interval.

    python3 scripts/paired.py test.csv [--reference planner] [--by-layout]
    python3 scripts/paired.py off.csv on.csv --labels student,student+guard --reference student

Standard library only.
"""
import argparse
import csv
import math
import random
from collections import defaultdict


def wilson(k, n, z=1.959964):
    if n == 0:
        return (float("nan"), float("nan"))
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (max(0.0, c - h), min(1.0, c + h))


def bootstrap(values_by_policy, draws=10000, seed=0):
    """Mean and 95% interval per policy, resampling the same worlds for all."""
    n = len(next(iter(values_by_policy.values())))
    rng = random.Random(seed)
    idx = [[rng.randrange(n) for _ in range(n)] for _ in range(draws)]
    out = {}
    for name, v in values_by_policy.items():
        means = sorted(sum(v[i] for i in d) / n for d in idx)
        out[name] = (sum(v) / n, means[int(0.025 * draws)], means[int(0.975 * draws) - 1])
    return out


def table(rows, policies, reference):
    by = defaultdict(dict)
    for r in rows:
        by[r["policy"]][(r["world"], r["episode_seed"])] = r
    keys = sorted(set.intersection(*(set(by[p]) for p in policies)))
    if not keys:
        return ["(no episodes shared by every policy)"]
    follow = {p: [float(by[p][k]["follow_rate"]) for k in keys] for p in policies}
    if reference in follow:
        for p in policies:
            if p != reference:
                follow[f"{p} - {reference}"] = [a - b for a, b in zip(follow[p], follow[reference])]
    ci = bootstrap(follow)
    lines = [
        f"| policy | episodes | follow rate [95% CI] | collisions [95% CI] |",
        "|---|---|---|---|",
    ]
    for p in policies:
        k = sum(by[p][key]["collided"] == "true" for key in keys)
        lo, hi = wilson(k, len(keys))
        m, a, b = ci[p]
        lines.append(
            f"| {p} | {len(keys)} | {m:.3f} [{a:.3f}, {b:.3f}] | {k / len(keys):.3f} [{lo:.3f}, {hi:.3f}] |"
        )
    for name, (m, a, b) in ci.items():
        if " - " in name:
            lines.append(f"| {name} (paired) | {len(keys)} | {m:+.3f} [{a:+.3f}, {b:+.3f}] | |")
    return lines


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("csv", nargs="+")
    ap.add_argument("--reference", default="planner", help="policy the paired differences are taken to")
    ap.add_argument("--by-layout", action="store_true", help="also a table per layout")
    ap.add_argument("--names", default="", help="policy=short,... renames for the table")
    ap.add_argument("--labels", default="", help="short,...: one per CSV, naming every row of it (the same policy file with and without the guard, from two evals)")
    a = ap.parse_args()
    labels = [l for l in a.labels.split(",") if l]
    if labels and len(labels) != len(a.csv):
        ap.error(f"--labels {a.labels!r}: {len(labels)} labels for {len(a.csv)} CSVs (expected one per CSV)")
    pairs = [kv for kv in a.names.split(",") if kv]
    bad = [kv for kv in pairs if "=" not in kv]
    if bad:
        ap.error(f"--names {a.names!r}: {bad[0]!r} is not POLICY=SHORT (expected e.g. planner=teacher,runs/x/best.safetensors=student)")
    rename = dict(kv.split("=", 1) for kv in pairs)
    rows = []
    for i, path in enumerate(a.csv):
        with open(path, newline="") as f:
            for r in csv.DictReader(f):
                r["policy"] = labels[i] if labels else rename.get(r["policy"], r["policy"])
                rows.append(r)
    policies = list(dict.fromkeys(r["policy"] for r in rows))
    print("\n".join(table(rows, policies, a.reference)))
    if a.by_layout:
        layouts = sorted({r.get("layout", "") for r in rows})
        for layout in layouts:
            print(f"\n**{layout or 'named world'}**\n")
            print("\n".join(table([r for r in rows if r.get("layout", "") == layout], policies, a.reference)))


if __name__ == "__main__":
    main()
