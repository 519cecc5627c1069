#!/bin/sh
# PyTorch and skyfollow (f32 and bf16) D3QN updates side by side, in
# interleaved rounds so that all three see the same machine load.
# Usage: bench/side_by_side.sh [ROUNDS] [PYTHON]   (from the repository root,
# after `cargo build --release -p skyfollow`).
rounds=${1:-4}
py=${2:-bench/.venv/bin/python}
sky=target/release/skyfollow
for t in 1 2; do
  r=1
  while [ "$r" -le "$rounds" ]; do
    echo "round $r threads $t load $(cut -d' ' -f1 /proc/loadavg)"
    "$py" bench/pytorch_d3qn.py --json --threads "$t" 2>/dev/null
    "$sky" bench train --json --threads "$t" --precision f32
    "$sky" bench train --json --threads "$t" --precision bf16
    r=$((r + 1))
  done
done
