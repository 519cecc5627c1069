#!/usr/bin/env bash
# The ONNX export against skyfollow's own Q-values (check.py, docs/deploy.md).
#
# Creates the virtual environment if missing (onnx, onnxruntime and numpy
# from PyPI, pinned), builds the skyfollow binary (SKYFOLLOW_BIN names one
# to use instead), then exports each shipped policy
# (models/*.safetensors, or the policy files given as arguments), checks each
# model with onnx's full checker and compares onnxruntime's Q-values with
# skyfollow's on random and recorded observations, printing the batch-1
# latency of both. Exits non-zero if anything fails. ONNX_VENV overrides the
# venv location; ONNX_SUMMARY=FILE also writes the results as JSON.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
venv="${ONNX_VENV:-$here/.venv}"
source "$root/tests/lib/venv.sh"

ensure_venv "$venv" "onnx onnxruntime numpy" "onnx, onnxruntime, numpy" \
    "onnx==1.24.0" "onnxruntime==1.32.0" "numpy==2.4.6"

cd "$root"
bin="${SKYFOLLOW_BIN:-}"
if [ -z "$bin" ]; then
    # The dev-profile binary, which `cargo test --workspace` has built in CI
    # (a release build would add about 10 minutes cold). The agent crate and
    # every dependency are opt-level 3 in dev too, so its Q-values are the
    # release build's; docs/deploy.md's latencies are the release binary's.
    bin="$(skyfollow_debug_bin "$venv/bin/python")"
fi

if [ "$#" -gt 0 ]; then policies=("$@"); else policies=(models/*.safetensors); fi
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
timeout 600 "$venv/bin/python" "$here/check.py" --bin "$bin" --work "$work" \
    ${ONNX_SUMMARY:+--summary "$ONNX_SUMMARY"} "${policies[@]}"
