#!/usr/bin/env bash
# Converts the SSDLite detector's frozen TensorFlow graph to ONNX, cut where
# skyfollow's tract engine cuts it (`[detector.ssdlite.graph]`: the input at
# Preprocessor/sub, the outputs concat and concat_1), and checks the
# conversion against TensorFlow with onnxruntime: the model of
# `[detector.ssdlite] engine = "onnxruntime"` (docs/detectors.md, "A second
# engine: onnxruntime").
#   $SKYFOLLOW_MODELS (default ~/.cache/skyfollow/models)/ssdlite/
#       frozen_inference_graph.pb  (skyfollow models fetch ssdlite) ->
#       ssdlite.onnx beside it;
#   a venv at $VENV (default .venv-ssdlite-onnx) with the pinned packages
#       below, from the Python package index (the only download).
# Then prints the largest difference of the two outputs on the test photos
# (scripts/fetch-test-assets.sh) and each engine's one-thread latency.
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
MODELS=${SKYFOLLOW_MODELS:-${XDG_CACHE_HOME:-$HOME/.cache}/skyfollow/models}
VENV=${VENV:-$ROOT/.venv-ssdlite-onnx}
PB=$MODELS/ssdlite/frozen_inference_graph.pb
OUT=$MODELS/ssdlite/ssdlite.onnx
ASSETS=${SKYFOLLOW_TEST_ASSETS:-$ROOT/test-assets}

if [ ! -f "$PB" ]; then
    echo "no $PB: run \`skyfollow models fetch ssdlite\` first" >&2
    exit 2
fi
if [ ! -x "$VENV/bin/python" ]; then
    python3 -m venv "$VENV"
    "$VENV/bin/pip" install -q tensorflow-cpu==2.22.0 tf2onnx==1.17.0 onnxruntime==1.32.0 \
        pillow numpy
fi
export TF_CPP_MIN_LOG_LEVEL=3
"$VENV/bin/python" -m tf2onnx.convert --graphdef "$PB" --inputs Preprocessor/sub:0 \
    --outputs concat:0,concat_1:0 --opset 17 --output "$OUT" 2>&1 | grep -E 'ERROR|saved' || true
test -f "$OUT"
"$VENV/bin/python" "$ROOT/scripts/ssdlite_onnx_check.py" "$PB" "$OUT" "$ASSETS"/*.png
