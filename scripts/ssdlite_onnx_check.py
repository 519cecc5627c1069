"""SSDLite: the frozen TF graph (cut at Preprocessor/sub -> concat, concat_1) against
its tf2onnx conversion run by onnxruntime: agreement on real photos and one-thread latency
(scripts/ssdlite-onnx.sh runs it)."""
import sys, time, json
import numpy as np
import tensorflow as tf
import onnxruntime as ort
from PIL import Image

pb, onnx_path, images = sys.argv[1], sys.argv[2], sys.argv[3:]
gd = tf.compat.v1.GraphDef()
gd.ParseFromString(open(pb, "rb").read())
g = tf.Graph()
with g.as_default():
    tf.import_graph_def(gd, name="")
cfg = tf.compat.v1.ConfigProto(intra_op_parallelism_threads=1, inter_op_parallelism_threads=1)
sess = tf.compat.v1.Session(graph=g, config=cfg)
so = ort.SessionOptions(); so.intra_op_num_threads = 1; so.inter_op_num_threads = 1
o = ort.InferenceSession(onnx_path, so, providers=["CPUExecutionProvider"])
inp = o.get_inputs()[0].name
worst = [0.0, 0.0]
for path in images:
    im = Image.open(path).convert("RGB").resize((300, 300), Image.BILINEAR)
    x = (np.asarray(im, np.float32) * (2.0 / 255.0) - 1.0)[None]
    t = sess.run(["concat:0", "concat_1:0"], {"Preprocessor/sub:0": x})
    r = o.run(None, {inp: x})
    for i in range(2):
        worst[i] = max(worst[i], float(np.abs(t[i] - r[i]).max()))
x = np.random.default_rng(0).uniform(-1, 1, (1, 300, 300, 3)).astype(np.float32)
def lat(f, n=50):
    f(); ts = []
    for _ in range(n):
        a = time.perf_counter(); f(); ts.append(time.perf_counter() - a)
    return float(np.median(ts) * 1e3)
print(json.dumps({
    "images": len(images),
    "max_abs_diff_box_encodings": worst[0],
    "max_abs_diff_class_logits": worst[1],
    "onnxruntime_version": ort.__version__,
    "tensorflow_version": tf.__version__,
    "latency_ms_onnxruntime_1thread": lat(lambda: o.run(None, {inp: x})),
    "latency_ms_tensorflow_1thread": lat(lambda: sess.run(["concat:0", "concat_1:0"], {"Preprocessor/sub:0": x})),
}, indent=1))
