use super::proto::*;
use super::*;
use prost::Message;
use skyfollow_agent::{Agent, AgentConfig};
use std::collections::HashMap;

/// Not square, and large enough that the trunk ends in 3x4 positions (not
/// 1x1 as at 42x42), so that the flatten order and a swapped height and
/// width show in the Q-values.
const SHAPE: ObsShape = ObsShape {
    frames: 3,
    height: 52,
    width: 60,
};

fn table(n: usize) -> Vec<ActionSpec> {
    (0..n)
        .map(|i| ActionSpec {
            forward: i as f32 * 0.5,
            vertical: -0.5,
            yaw_rate_deg: 30.0 - i as f32,
        })
        .collect()
}

/// The bytes of a freshly initialised policy file for [`SHAPE`] with
/// `n_actions` outputs and `actions` (if any) as its action table metadata.
fn policy_bytes(n_actions: usize, actions: Option<String>) -> Vec<u8> {
    let cfg = AgentConfig {
        buffer_size: 1000,
        ..AgentConfig::default()
    };
    let mut agent = Agent::new(cfg, SHAPE, n_actions, 1000, 7).unwrap();
    if let Some(a) = actions {
        agent.set_policy_metadata(POLICY_ACTIONS_KEY, a);
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("p.safetensors");
    agent.save_weights(&path).unwrap();
    std::fs::read(path).unwrap()
}

fn exported(n_actions: usize) -> (Vec<u8>, ModelProto) {
    let bytes = policy_bytes(
        n_actions,
        Some(serde_json::to_string(&table(n_actions)).unwrap()),
    );
    let model = policy_to_onnx(&bytes, "runs/x/final.safetensors").unwrap();
    (bytes, model)
}

fn attr<'n>(n: &'n NodeProto, name: &str) -> &'n AttributeProto {
    n.attribute
        .iter()
        .find(|a| a.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("{:?} has no attribute {name}", n.name))
}

fn dims(v: &ValueInfoProto) -> Vec<DimensionValue> {
    let t = v.r#type.as_ref().unwrap().tensor_type.as_ref().unwrap();
    assert_eq!(t.elem_type, Some(data_type::FLOAT));
    t.shape
        .as_ref()
        .unwrap()
        .dim
        .iter()
        .map(|d| d.value.clone().unwrap())
        .collect()
}

#[test]
fn the_graph_is_the_d3qn_node_for_node() {
    let (_, m) = exported(5);
    assert_eq!((m.ir_version, m.opset_import.len()), (Some(8), 1));
    assert_eq!(m.opset_import[0].version, Some(17));
    let g = m.graph.as_ref().unwrap();
    let ops: Vec<&str> = g
        .node
        .iter()
        .map(|n| n.op_type.as_deref().unwrap())
        .collect();
    assert_eq!(
        ops,
        [
            "Div",
            "Conv",
            "Relu",
            "Conv",
            "Relu",
            "Conv",
            "Relu",
            "Flatten",
            "Gemm",
            "Relu",
            "Gemm",
            "Gemm",
            "Relu",
            "Gemm",
            "ReduceMean",
            "Sub",
            "Add"
        ]
    );
    let convs: Vec<&NodeProto> = g
        .node
        .iter()
        .filter(|n| n.op_type.as_deref() == Some("Conv"))
        .collect();
    let strides: Vec<Vec<i64>> = convs
        .iter()
        .map(|n| attr(n, "strides").ints.clone())
        .collect();
    let kernels: Vec<Vec<i64>> = convs
        .iter()
        .map(|n| attr(n, "kernel_shape").ints.clone())
        .collect();
    assert_eq!(strides, [[4, 4], [2, 2], [1, 1]]);
    assert_eq!(kernels, [[8, 8], [4, 4], [3, 3]]);
    for n in g
        .node
        .iter()
        .filter(|n| n.op_type.as_deref() == Some("Gemm"))
    {
        assert_eq!(attr(n, "transB").i, Some(1));
    }
    let mean = &g.node[14];
    assert_eq!(
        (attr(mean, "axes").ints.clone(), attr(mean, "keepdims").i),
        (vec![1], Some(1))
    );
    assert_eq!(attr(&g.node[7], "axis").i, Some(1));
    // Each node reads the graph input, an initializer or an earlier node's output.
    let mut known: Vec<&str> = g
        .initializer
        .iter()
        .map(|t| t.name.as_deref().unwrap())
        .collect();
    known.push(INPUT);
    for n in &g.node {
        for i in &n.input {
            assert!(
                known.contains(&i.as_str()),
                "{:?} reads unknown {i}",
                n.name
            );
        }
        known.extend(n.output.iter().map(String::as_str));
    }
    assert_eq!(g.node[0].input, [INPUT, "pixel_scale"]);
    assert_eq!(g.node.last().unwrap().output, [OUTPUT]);
    let batch = DimensionValue::DimParam(BATCH.into());
    let d = |v: usize| DimensionValue::DimValue(v as i64);
    assert_eq!(
        (g.input.len(), g.input[0].name.as_deref()),
        (1, Some(INPUT))
    );
    assert_eq!(dims(&g.input[0]), [batch.clone(), d(3), d(52), d(60)]);
    assert_eq!(
        (g.output.len(), g.output[0].name.as_deref()),
        (1, Some(OUTPUT))
    );
    assert_eq!(dims(&g.output[0]), [batch, d(5)]);
}

#[test]
fn the_model_round_trips_through_protobuf_and_its_file() {
    let (_, m) = exported(3);
    let bytes = m.encode_to_vec();
    assert_eq!(ModelProto::decode(&bytes[..]).unwrap(), m);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("policy.onnx");
    write_model(&m, &path).unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), bytes);
}

#[test]
fn field_numbers_on_the_wire_are_onnx_protos() {
    // Tag byte = field number << 3 | wire type (0 varint, 2 length-delimited).
    let opset = OperatorSetIdProto {
        domain: Some(String::new()),
        version: Some(17),
    };
    assert_eq!(opset.encode_to_vec(), [1 << 3 | 2, 0, 2 << 3, 17]);
    let t = TensorProto {
        dims: vec![2, 3],
        data_type: Some(data_type::FLOAT),
        name: Some("w".into()),
        raw_data: Some(vec![9]),
        doc_string: None,
    };
    // dims unpacked (proto2): one tag per value.
    assert_eq!(
        t.encode_to_vec(),
        [8, 2, 8, 3, 16, 1, 8 << 3 | 2, 1, b'w', 9 << 3 | 2, 1, 9]
    );
    let a = AttributeProto {
        name: Some("axes".into()),
        ints: vec![1],
        r#type: Some(attribute_type::INTS),
        ..Default::default()
    };
    // name 1, ints 8, type 20 (two-byte tag 0xa0 0x01).
    assert_eq!(
        a.encode_to_vec(),
        [10, 4, b'a', b'x', b'e', b's', 8 << 3, 1, 0xa0, 1, 7]
    );
    let d = Dimension {
        value: Some(DimensionValue::DimParam("N".into())),
    };
    assert_eq!(d.encode_to_vec(), [2 << 3 | 2, 1, b'N']);
    let m = ModelProto {
        ir_version: Some(8),
        metadata_props: vec![StringStringEntryProto {
            key: Some("k".into()),
            value: Some("v".into()),
        }],
        ..Default::default()
    };
    // ir_version 1; metadata_props 14 (tag 0x72) holding key 1 and value 2.
    assert_eq!(
        m.encode_to_vec(),
        [8, 8, 14 << 3 | 2, 6, 10, 1, b'k', 18, 1, b'v']
    );
}

#[test]
fn metadata_carries_the_action_table_the_shape_and_the_files_hash() {
    let (bytes, m) = exported(4);
    let get = |k| metadata(&m, k).unwrap_or_else(|| panic!("no metadata {k}"));
    let actions: Vec<ActionSpec> = serde_json::from_str(get(keys::ACTIONS)).unwrap();
    assert_eq!(actions, table(4));
    let shape: serde_json::Value = serde_json::from_str(get(keys::OBSERVATION_SHAPE)).unwrap();
    assert_eq!(
        shape,
        serde_json::json!({"frames": 3, "height": 52, "width": 60})
    );
    assert_eq!(get(keys::FRAME_STACK), "3");
    assert_eq!(get(keys::FORMAT), FORMAT);
    assert_eq!(get(keys::SOURCE_FILE), "final.safetensors");
    let hash = get(keys::SOURCE_SHA256);
    assert_eq!(hash, sha256_hex(&bytes));
    assert_eq!(hash.len(), 64);
    assert!(get(keys::INPUT_SCALING).contains("divides by 255"));
    assert!(get(keys::ACTIONS_UNITS).contains("NED, + down"));
    // sha256("abc"), FIPS 180-2's example.
    assert_eq!(
        sha256_hex(b"abc"),
        "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
    );
}

#[test]
fn initializers_are_the_policy_files_tensors_and_the_pixel_scale() {
    let (bytes, m) = exported(3);
    let t = Policy::tensors_of(&bytes, "p").unwrap();
    let g = m.graph.unwrap();
    assert_eq!(g.initializer.len(), 1 + t.members[0].len());
    let scale = &g.initializer[0];
    assert_eq!(
        (scale.name.as_deref(), scale.dims.len()),
        (Some("pixel_scale"), 0)
    );
    assert_eq!(scale.raw_data.as_deref(), Some(&255f32.to_le_bytes()[..]));
    for (init, (name, shape, values)) in g.initializer[1..].iter().zip(&t.members[0]) {
        assert_eq!(init.name.as_deref(), Some(*name));
        let dims: Vec<usize> = init.dims.iter().map(|&d| d as usize).collect();
        assert_eq!(&dims, shape);
        assert_eq!(init.data_type, Some(data_type::FLOAT));
        assert_eq!(floats(init.raw_data.as_ref().unwrap()), *values);
    }
}

fn floats(raw: &[u8]) -> Vec<f32> {
    raw.chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

/// A tensor of the little interpreter below: shape and values.
type T = (Vec<usize>, Vec<f32>);

/// Runs the exported graph on `x` by following its nodes with plain loops:
/// only the ops and attributes the export writes, each as the ONNX spec
/// defines it, so that a mistake in the graph (a transposed weight, the
/// flatten order, a missing scale) shows up in `cargo test`, before any
/// Python runtime.
fn run_graph(m: &ModelProto, x: T) -> T {
    let g = m.graph.as_ref().unwrap();
    let mut v: HashMap<String, T> = g
        .initializer
        .iter()
        .map(|t| {
            let d = t.dims.iter().map(|&d| d as usize).collect();
            (
                t.name.clone().unwrap(),
                (d, floats(t.raw_data.as_ref().unwrap())),
            )
        })
        .collect();
    v.insert(INPUT.into(), x);
    for n in &g.node {
        let i = |k: usize| v[&n.input[k]].clone();
        let out = match n.op_type.as_deref().unwrap() {
            "Div" => binary(i(0), i(1), |a, b| a / b),
            "Sub" => binary(i(0), i(1), |a, b| a - b),
            "Add" => binary(i(0), i(1), |a, b| a + b),
            "Relu" => {
                let (s, d) = i(0);
                (s, d.into_iter().map(|x| x.max(0.0)).collect())
            }
            "Conv" => conv(i(0), i(1), i(2), attr(n, "strides").ints[0] as usize),
            "Flatten" => {
                let (s, d) = i(0);
                (vec![s[0], s[1..].iter().product()], d)
            }
            "Gemm" => {
                let ((xs, x), (ws, w), (_, b)) = (i(0), i(1), i(2));
                let (rows, k, o) = (xs[0], xs[1], ws[0]);
                let mut y = vec![0.0; rows * o];
                for r in 0..rows {
                    for j in 0..o {
                        let dot: f32 = (0..k).map(|q| x[r * k + q] * w[j * k + q]).sum();
                        y[r * o + j] = dot + b[j];
                    }
                }
                (vec![rows, o], y)
            }
            "ReduceMean" => {
                let (s, d) = i(0);
                let means = d.chunks(s[1]).map(|r| r.iter().sum::<f32>() / s[1] as f32);
                (vec![s[0], 1], means.collect())
            }
            "Mean" => {
                let (s, mut sum) = i(0);
                for k in 1..n.input.len() {
                    sum.iter_mut().zip(i(k).1).for_each(|(a, b)| *a += b);
                }
                let k = n.input.len() as f32;
                (s, sum.into_iter().map(|x| x / k).collect())
            }
            op => panic!("op {op} not in the interpreter"),
        };
        v.insert(n.output[0].clone(), out);
    }
    v.remove(OUTPUT).unwrap()
}

/// Element-wise `f` with ONNX broadcasting for the cases the graph has: a
/// scalar, or `[N, 1]` against `[N, A]` either way round.
fn binary((sa, a): T, (sb, b): T, f: impl Fn(f32, f32) -> f32) -> T {
    let shape = if a.len() >= b.len() {
        sa.clone()
    } else {
        sb.clone()
    };
    let n: usize = shape.iter().product();
    let pick = |s: &[usize], d: &[f32], k: usize| match d.len() {
        1 => d[0],
        len if len == n => d[k],
        _ => d[k / (n / s[0])],
    };
    (
        shape,
        (0..n)
            .map(|k| f(pick(&sa, &a, k), pick(&sb, &b, k)))
            .collect(),
    )
}

fn conv((xs, x): T, (ws, w): T, (_, b): T, s: usize) -> T {
    let (n, c, h, wd) = (xs[0], xs[1], xs[2], xs[3]);
    let (o, k) = (ws[0], ws[2]);
    let (oh, ow) = ((h - k) / s + 1, (wd - k) / s + 1);
    let mut y = vec![0.0; n * o * oh * ow];
    for (bi, oc, oy, ox) in (0..n).flat_map(|bi| {
        (0..o)
            .flat_map(move |oc| (0..oh).flat_map(move |oy| (0..ow).map(move |ox| (bi, oc, oy, ox))))
    }) {
        let mut acc = b[oc];
        for ic in 0..c {
            for ky in 0..k {
                for kx in 0..k {
                    let xv = x[((bi * c + ic) * h + oy * s + ky) * wd + ox * s + kx];
                    acc += xv * w[((oc * c + ic) * k + ky) * k + kx];
                }
            }
        }
        y[((bi * o + oc) * oh + oy) * ow + ox] = acc;
    }
    (vec![n, o, oh, ow], y)
}

#[test]
fn the_graph_computes_the_policys_own_q_values_from_the_u8_observation() {
    let (bytes, m) = exported(6);
    let policy = Policy::from_bytes(&bytes, "p", SHAPE, 6).unwrap();
    let n = 3;
    let obs: Vec<u8> = (0..n * SHAPE.len())
        .map(|i| ((i * 7919) % 256) as u8)
        .collect();
    let x = obs.iter().map(|&v| v as f32).collect();
    let (shape, q) = run_graph(&m, (vec![n, 3, 52, 60], x));
    assert_eq!(shape, [n, 6]);
    for (b, row) in q.chunks(6).enumerate() {
        let want = policy
            .q_values(&obs[b * SHAPE.len()..(b + 1) * SHAPE.len()])
            .unwrap();
        let scale = want.iter().fold(1e-3f32, |m, v| m.max(v.abs()));
        for (g, w) in row.iter().zip(&want) {
            assert!(
                (g - w).abs() <= 1e-5 * scale,
                "observation {b}: graph {row:?}, policy {want:?}"
            );
        }
    }
}

#[test]
fn policies_without_a_usable_action_table_are_refused_naming_the_file() {
    let cases = [
        (policy_bytes(3, None), "no `actions` metadata"),
        (
            policy_bytes(3, Some(serde_json::to_string(&table(2)).unwrap())),
            "has 2 actions, but the network has 3 outputs",
        ),
        (
            policy_bytes(3, Some("[1, 2, 3]".into())),
            "is not an action table",
        ),
        (
            b"\x08\0\0\0\0\0\0\0{}      ".to_vec(),
            "not a skyfollow D3QN policy",
        ),
        (b"hello".to_vec(), "not a safetensors file"),
    ];
    for (bytes, want) in cases {
        let e = policy_to_onnx(&bytes, "bad.safetensors")
            .unwrap_err()
            .to_string();
        assert!(e.contains("bad.safetensors") && e.contains(want), "{e}");
    }
}

#[test]
fn a_packed_ensemble_exports_as_the_mean_of_its_members() {
    let actions = Some(serde_json::to_string(&table(4)).unwrap());
    let dir = tempfile::tempdir().unwrap();
    let mut sources = Vec::new();
    for seed in [1, 2] {
        let cfg = AgentConfig {
            buffer_size: 1000,
            ..AgentConfig::default()
        };
        let mut agent = Agent::new(cfg, SHAPE, 4, 1000, seed).unwrap();
        agent.set_policy_metadata(POLICY_ACTIONS_KEY, actions.clone().unwrap());
        let path = dir.path().join(format!("s{seed}.safetensors"));
        agent.save_weights(&path).unwrap();
        sources.push((std::fs::read(&path).unwrap(), path.display().to_string()));
    }
    let out = dir.path().join("ens.safetensors");
    skyfollow_agent::ensemble::pack(&sources, &out).unwrap();
    let m = policy_to_onnx(&std::fs::read(&out).unwrap(), "ens.safetensors").unwrap();
    let g = m.graph.as_ref().unwrap();
    let last = g.node.last().unwrap();
    assert_eq!(last.op_type.as_deref(), Some("Mean"));
    assert_eq!(last.input, ["m0.q_values", "m1.q_values"]);
    assert!(g
        .initializer
        .iter()
        .any(|t| t.name.as_deref() == Some("m1.adv2.bias")));
    let members: Vec<Policy> = sources
        .iter()
        .map(|(b, _)| Policy::from_bytes(b, "p", SHAPE, 4).unwrap())
        .collect();
    let obs: Vec<u8> = (0..SHAPE.len()).map(|i| ((i * 31) % 256) as u8).collect();
    let (_, q) = run_graph(
        &m,
        (vec![1, 3, 52, 60], obs.iter().map(|&v| v as f32).collect()),
    );
    let (a, b) = (
        members[0].q_values(&obs).unwrap(),
        members[1].q_values(&obs).unwrap(),
    );
    for ((g, x), y) in q.iter().zip(&a).zip(&b) {
        let want = (x + y) / 2.0;
        assert!((g - want).abs() <= 1e-5 * (1.0 + want.abs()), "{g} {want}");
    }
}
