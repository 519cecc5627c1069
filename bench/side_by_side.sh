#!/usr/bin/env bash
# PyTorch and skyfollow D3QN updates side by side, robustly: ROUNDS
# alternating pairs (the order flips every round, so neither always runs
# first), then the median of the pairwise ratios skyfollow / PyTorch with
# their spread. This VM's speed drifts by up to 40% within minutes; only a
# ratio of two runs made back to back means anything, and only the median of
# several such ratios is worth quoting.
#
# Then the sweep table: updates/s summed over concurrent `bench train`
# processes, for jobs x threads = 1x2 and 2x1 (what `compare --jobs` chooses
# between on 2 cores).
#
# Usage (from the repository root, after `cargo build --release -p skyfollow`
# and the PyTorch setup of bench/README.md):
#   bench/side_by_side.sh [ROUNDS] [PYTHON] [THREADS]
# STEPS (default 100) sets the timed updates of every run: at 20, a run is
# about a second and one slow second moves a ratio by half.
set -euo pipefail
rounds=${1:-5}
py=${2:-bench/.venv/bin/python}
threads=${3:-2}
steps=${STEPS:-100}
sky=${SKYFOLLOW_BIN:-target/release/skyfollow}
log=$(mktemp)
for r in $(seq 1 "$rounds"); do
  echo "round $r (threads $threads, load $(cut -d' ' -f1 /proc/loadavg))" >&2
  if [ $((r % 2)) -eq 1 ]; then
    t=$("$py" bench/pytorch_d3qn.py --json --steps "$steps" --threads "$threads" 2>/dev/null | tail -1)
    s=$("$sky" bench train --json --steps "$steps" --threads "$threads" | tail -1)
  else
    s=$("$sky" bench train --json --steps "$steps" --threads "$threads" | tail -1)
    t=$("$py" bench/pytorch_d3qn.py --json --steps "$steps" --threads "$threads" 2>/dev/null | tail -1)
  fi
  echo "$t" >&2; echo "$s" >&2
  printf '%s\t%s\n' "$t" "$s" >> "$log"
done
echo "sweep: 1 job x 2 threads" >&2
one=$("$sky" bench train --json --steps "$steps" --threads 2 | tail -1)
echo "sweep: 2 jobs x 1 thread" >&2
a=$(mktemp); b=$(mktemp)
"$sky" bench train --json --steps "$steps" --threads 1 | tail -1 > "$a" &
"$sky" bench train --json --steps "$steps" --threads 1 | tail -1 > "$b"
wait
python3 - "$log" "$one" "$(cat "$a")" "$(cat "$b")" <<'PY'
import json, statistics, sys
pairs = [l.split("\t") for l in open(sys.argv[1]).read().splitlines()]
ratios, torch, sky = [], [], []
for t, s in pairs:
    t, s = json.loads(t), json.loads(s)
    torch.append(t["updates_per_sec"]); sky.append(s["updates_per_sec"])
    ratios.append(s["updates_per_sec"] / t["updates_per_sec"])
q = statistics.quantiles(ratios, n=4) if len(ratios) > 1 else ratios * 3
print(f"pairs: {len(ratios)}")
print("ratios skyfollow/pytorch: " + ", ".join(f"{r:.2f}" for r in ratios))
print(f"median ratio: {statistics.median(ratios):.2f}x (min {min(ratios):.2f}, quartiles {q[0]:.2f}-{q[2]:.2f}, max {max(ratios):.2f})")
print(f"median updates/s: pytorch {statistics.median(torch):.1f}, skyfollow {statistics.median(sky):.1f}")
one = json.loads(sys.argv[2])["updates_per_sec"]
two = [json.loads(x)["updates_per_sec"] for x in sys.argv[3:5]]
print("| jobs x threads | updates/s (sum over jobs) |\n|---|---|")
print(f"| 1 x 2 | {one:.1f} |")
print(f"| 2 x 1 | {sum(two):.1f} ({two[0]:.1f} + {two[1]:.1f}) |")
PY
rm -f "$log" "$a" "$b"
