#!/usr/bin/env bash
# Fails when a tracked file outside models/ is a checkpoint, optimizer state
# or replay buffer (a .safetensors file, or anything under a checkpoints/
# folder), or is larger than 2 MB: results are configs, metrics.csv,
# evals.csv, summaries, per-world rows and plots; the shipped followers in
# models/ are the only weights in git (issue 29).
# No exceptions: the fuzz targets that read weights generate their seeds at
# run time (scripts/fuzz.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
limit=$((2 * 1024 * 1024))
allowed='^models/'
bad=0
while IFS= read -r -d '' f; do
    [[ -f "$f" ]] || continue
    [[ "$f" =~ $allowed ]] && continue
    size=$(stat -c %s "$f")
    if [[ "$f" == *.safetensors || "$f" == */checkpoints/* ]]; then
        echo "tracked weights or checkpoint outside models/: $f ($size bytes)"
        bad=1
    elif ((size > limit)); then
        echo "tracked file over 2 MB: $f ($size bytes)"
        bad=1
    fi
done < <(git ls-files -z)
if ((bad)); then
    echo "commit configs, metrics and plots instead; weights belong in runs/ (ignored) or models/" >&2
    exit 1
fi
echo "tracked files: no weights outside models/, none over 2 MB"
