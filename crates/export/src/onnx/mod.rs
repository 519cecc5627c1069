//! A policy file's D3QN as an ONNX model (`skyfollow export onnx`), so that
//! a follower trained here runs under any ONNX runtime (onnxruntime on a
//! companion computer, for one) without skyfollow.
//!
//! The graph is the network of `skyfollow_agent::qnet` node for node, with
//! opset 17 and IR version 8 (opset 17 still takes `ReduceMean`'s axes as an
//! attribute; from 18 they are an input; IR 8 is what opset 17 shipped
//! with, so older runtimes load it):
//!
//! ```text
//! obs [N,k,H,W] -Div 255- Conv 8x8/4 - Relu - Conv 4x4/2 - Relu - Conv 3x3/1 - Relu - Flatten(1)
//!   value:      Gemm(transB) - Relu - Gemm(transB)           -> v [N,1]
//!   advantages: Gemm(transB) - Relu - Gemm(transB)           -> a [N,A]
//!   q_values = Add(v, Sub(a, ReduceMean(a, axes=[1], keepdims=1)))
//! ```
//!
//! The input is the observation exactly as skyfollow's `Policy::act` takes
//! it: the `k` stacked u8 frames, oldest first, as floats `0..=255`. The
//! policy divides by 255 before its network (`replay::u8_to_unit`, `v as
//! f32 / 255.0`), so the graph starts with that division ([`PIXEL_SCALE`]):
//! a division, not a multiplication by `1/255`, which gives the same f32
//! bits as skyfollow's table. The weights keep their names and PyTorch
//! layout (`conv1.weight` `[O, C, KH, KW]`, `value1.weight` `[out, in]`,
//! hence `transB = 1`); the trunk's flatten is NCHW's, which is the order
//! the policy file's dense weights are in (candle's `flatten_from(1)`).
//!
//! Everything a deployment needs besides the weights travels in the model's
//! `metadata_props` ([`keys`]): the action table (what each output column
//! commands), the observation shape and frame stack, the input scale and
//! the SHA-256 of the source policy file.

pub mod proto;

use proto::{
    attribute_type, data_type, AttributeProto, Dimension, DimensionValue, GraphProto, ModelProto,
    NodeProto, OperatorSetIdProto, StringStringEntryProto, TensorProto, TensorShapeProto,
    TypeProto, TypeProtoTensor, ValueInfoProto,
};
use sha2::{Digest, Sha256};
use skyfollow_agent::qnet::{Param, CONV_LAYERS};
use skyfollow_agent::{ensemble, AgentError, ObsShape, Policy, PolicyTensors};
use skyfollow_task::ActionSpec;
use std::path::Path;

/// ONNX IR version of the file.
pub const IR_VERSION: i64 = 8;
/// Version of the default (`ai.onnx`) operator set.
pub const OPSET: i64 = 17;
/// The graph's input: `float [N, frames, height, width]`, values `0..=255`.
pub const INPUT: &str = "obs";
/// The graph's output: `float [N, actions]`.
pub const OUTPUT: &str = "q_values";
/// The symbolic batch dimension of the input and output.
pub const BATCH: &str = "N";
/// What the first node divides the input by: skyfollow's u8 pixel `v`
/// enters the network as `v / 255`.
pub const PIXEL_SCALE: f32 = 255.0;
/// The `format` metadata value of an exported model.
pub const FORMAT: &str = "skyfollow-d3qn-onnx";

/// The policy-file metadata key holding its action table (JSON list of
/// `{forward, vertical, yaw_rate_deg}`): `skyfollow_train::policies::ACTIONS_KEY`,
/// which this crate does not depend on (a CLI test keeps the two equal).
pub const POLICY_ACTIONS_KEY: &str = "actions";

/// The `metadata_props` keys of an exported model.
pub mod keys {
    /// [`super::FORMAT`].
    pub const FORMAT: &str = "format";
    /// The action table, JSON: `[{"forward": m/s, "vertical": m/s,
    /// "yaw_rate_deg": deg/s}, ...]`, entry `i` for output column `i`.
    pub const ACTIONS: &str = "actions";
    /// The action table's frame, units and signs, in words.
    pub const ACTIONS_UNITS: &str = "actions_units";
    /// `{"frames": k, "height": H, "width": W}`: the input without its batch dimension.
    pub const OBSERVATION_SHAPE: &str = "observation_shape";
    /// `k`: consecutive frames per observation, oldest first.
    pub const FRAME_STACK: &str = "frame_stack";
    /// What one input value is and how the graph scales it, in words.
    pub const INPUT_SCALING: &str = "input_scaling";
    /// Lower-case hex SHA-256 of the source policy file's bytes.
    pub const SOURCE_SHA256: &str = "source_sha256";
    /// The source policy file's name (without its directory).
    pub const SOURCE_FILE: &str = "source_file";
}

/// [`keys::ACTIONS_UNITS`]'s value.
pub const ACTIONS_UNITS: &str = "body frame; forward: m/s, + ahead (negative flies backwards); \
    vertical: m/s, NED, + down (negative climbs); yaw_rate_deg: deg/s, + turns right (clockwise \
    seen from above); entry i is the command of output column i (the greedy action is the argmax)";

/// [`keys::INPUT_SCALING`]'s value.
pub const INPUT_SCALING: &str = "obs holds skyfollow's u8 observation as float 0..255: each \
    value is a depth pixel, min(d, d_max) / d_max * 255 rounded (near is dark), with the detected \
    person's box filled with 255, frames oldest first; the graph's first node divides by 255 (node \
    `scale`), as skyfollow's policy does before its network";

/// Why an export failed; every message names the file and what was expected.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The policy file could not be read or is not a skyfollow policy.
    #[error(transparent)]
    Policy(#[from] AgentError),
    /// A policy file with something the export needs missing or wrong.
    #[error("{0}")]
    Format(String),
}

/// The ONNX model of the policy file `bytes` (`origin` names it in errors):
/// the graph of the module docs with the file's weights, and the metadata.
pub fn policy_to_onnx(bytes: &[u8], origin: &str) -> Result<ModelProto, ExportError> {
    let tensors = Policy::tensors_of(bytes, origin)?;
    for (key, what) in [
        (
            "proprio",
            "the drone's state painted into its frames' top rows",
        ),
        (
            "scan",
            "the drone's remembered surroundings painted into its frames' bottom rows",
        ),
        (
            "target",
            "the person's last sighting painted into its frames' top rows",
        ),
    ] {
        if tensors.metadata.get(key).map(String::as_str) == Some("true") {
            return Err(ExportError::Format(format!(
                "{origin}: trained with task.observation.{key} ({what}), which a runtime \
                 outside skyfollow would have to paint as crates/task's encoder does; not \
                 exported"
            )));
        }
    }
    let actions = action_table(&tensors, origin)?;
    let shape = tensors.shape;
    let source_file = Path::new(origin)
        .file_name()
        .map_or_else(|| origin.to_string(), |n| n.to_string_lossy().into_owned());
    let meta = [
        (keys::FORMAT, FORMAT.to_string()),
        (keys::ACTIONS, serde_json::to_string(&actions).map_err(json_error)?),
        (keys::ACTIONS_UNITS, ACTIONS_UNITS.to_string()),
        (
            keys::OBSERVATION_SHAPE,
            serde_json::json!({"frames": shape.frames, "height": shape.height, "width": shape.width})
                .to_string(),
        ),
        (keys::FRAME_STACK, shape.frames.to_string()),
        (keys::INPUT_SCALING, INPUT_SCALING.to_string()),
        (keys::SOURCE_SHA256, sha256_hex(bytes)),
        (keys::SOURCE_FILE, source_file.clone()),
    ];
    Ok(ModelProto {
        ir_version: Some(IR_VERSION),
        producer_name: Some("skyfollow".into()),
        producer_version: Some(env!("CARGO_PKG_VERSION").into()),
        domain: None,
        model_version: None,
        doc_string: Some(format!(
            "skyfollow D3QN follower exported from {source_file}: Q-values of {} body-frame \
             velocity actions (metadata `actions`) for a stack of {} depth frames of {}x{}. {}",
            tensors.n_actions, shape.frames, shape.height, shape.width, INPUT_SCALING
        )),
        graph: Some(graph(&tensors)),
        opset_import: vec![OperatorSetIdProto {
            domain: Some(String::new()),
            version: Some(OPSET),
        }],
        metadata_props: meta
            .into_iter()
            .map(|(k, v)| StringStringEntryProto {
                key: Some(k.to_string()),
                value: Some(v),
            })
            .collect(),
    })
}

/// Writes `model` to `path` (atomically: a `.tmp` file renamed over it).
pub fn write_model(model: &ModelProto, path: &Path) -> Result<(), ExportError> {
    let bytes = prost::Message::encode_to_vec(model);
    skyfollow_agent::io::write_atomic(path, |w| Ok(std::io::Write::write_all(w, &bytes)?))?;
    Ok(())
}

/// The value of metadata key `key` of `model`, if present.
pub fn metadata<'m>(model: &'m ModelProto, key: &str) -> Option<&'m str> {
    model
        .metadata_props
        .iter()
        .find(|e| e.key.as_deref() == Some(key))
        .and_then(|e| e.value.as_deref())
}

/// Lower-case hex SHA-256 of `bytes`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

fn json_error(e: serde_json::Error) -> ExportError {
    ExportError::Format(format!("action table: {e}"))
}

/// The policy file's action table: present, one entry per output, finite.
/// A deployment cannot fly a column it cannot name, so a file without one
/// (written before the trainer recorded it) is refused.
fn action_table(t: &PolicyTensors, origin: &str) -> Result<Vec<ActionSpec>, ExportError> {
    let bad = |m: String| ExportError::Format(format!("{origin}: {m}"));
    let json = t.metadata.get(POLICY_ACTIONS_KEY).ok_or_else(|| {
        bad(format!(
            "no `{POLICY_ACTIONS_KEY}` metadata (the action table): expected a policy file \
             written by `skyfollow train`, which records the table its outputs command"
        ))
    })?;
    let actions: Vec<ActionSpec> = serde_json::from_str(json).map_err(|e| {
        bad(format!(
            "metadata `{POLICY_ACTIONS_KEY}` = {json:?} is not an action table ({e}): expected a \
             JSON list of {{forward, vertical, yaw_rate_deg}}"
        ))
    })?;
    if actions.len() != t.n_actions {
        return Err(bad(format!(
            "metadata `{POLICY_ACTIONS_KEY}` has {} actions, but the network has {} outputs",
            actions.len(),
            t.n_actions
        )));
    }
    if let Some((i, a)) = actions.iter().enumerate().find(|(_, a)| {
        ![a.forward, a.vertical, a.yaw_rate_deg]
            .iter()
            .all(|v| v.is_finite())
    }) {
        return Err(bad(format!(
            "action {i} of metadata `{POLICY_ACTIONS_KEY}` is {a:?}: expected finite values"
        )));
    }
    Ok(actions)
}

/// The D3QN graph with the policy's weights as initializers; for a packed
/// ensemble, each member's network under its tensor prefix (`m0.`, ...) and
/// `q_values = Mean` of theirs.
fn graph(t: &PolicyTensors) -> GraphProto {
    let mut g = Graph::default();
    g.initializer(
        "pixel_scale",
        &[],
        &[PIXEL_SCALE],
        "skyfollow's u8 to network input scale: x = obs / 255",
    );
    let x = g.node("Div", "scale", &[INPUT, "pixel_scale"], vec![]);
    let n = t.members.len();
    let qs: Vec<String> = t
        .members
        .iter()
        .enumerate()
        .map(|(i, params)| {
            let p = ensemble::prefix(n, i);
            let out = if n == 1 {
                OUTPUT.to_string()
            } else {
                format!("{p}q_values")
            };
            d3qn(&mut g, &x, params, &p, &out)
        })
        .collect();
    if n > 1 {
        let refs: Vec<&str> = qs.iter().map(String::as_str).collect();
        g.node_to("Mean", "ensemble_mean", &refs, vec![], OUTPUT);
    }
    let ObsShape {
        frames,
        height,
        width,
    } = t.shape;
    GraphProto {
        node: g.nodes,
        name: Some("skyfollow_d3qn".into()),
        initializer: g.inits,
        doc_string: Some(format!(
            "D3QN: Nature-DQN trunk, dueling head, Q = V + (A - mean(A)); the input divided by \
             255 first (node `scale`){}",
            if n > 1 {
                format!("; an ensemble of {n} such networks (prefixes m0. to m{}.), q_values the mean of theirs", n - 1)
            } else {
                String::new()
            }
        )),
        input: vec![value_info(
            INPUT,
            &[frames, height, width],
            &format!(
                "{frames} stacked {height}x{width} depth frames, oldest first, as float 0..255 \
                 (skyfollow's u8 observation); divided by 255 in the graph"
            ),
        )],
        output: vec![value_info(
            OUTPUT,
            &[t.n_actions],
            "Q-value of each action of the metadata's `actions` table; the policy flies the argmax",
        )],
    }
}

/// One D3QN from `x` (the scaled input) to its Q-values `out`, its
/// initializers and nodes named with `p` before the policy file's names.
fn d3qn(
    g: &mut Graph,
    x: &str,
    params: &[(&'static str, Vec<usize>, Vec<f32>)],
    p: &str,
    out: &str,
) -> String {
    for (name, dims, values) in params {
        g.initializer(&format!("{p}{name}"), dims, values, "");
    }
    let named = |w: Param| format!("{p}{}", w.name());
    let layer_of = |w: Param| format!("{p}{}", &w.name()[..w.name().len() - ".weight".len()]);
    let mut x = x.to_string();
    for ((w, b), (_, k, s)) in Param::CONVS.into_iter().zip(CONV_LAYERS) {
        let layer = layer_of(w);
        let k = k as i64;
        let s = s as i64;
        let attrs = vec![ints("kernel_shape", &[k, k]), ints("strides", &[s, s])];
        let c = g.node("Conv", &layer, &[&x, &named(w), &named(b)], attrs);
        x = g.node("Relu", &format!("{layer}.relu"), &[&c], vec![]);
    }
    let flat = g.node(
        "Flatten",
        &format!("{p}flatten"),
        &[&x],
        vec![int("axis", 1)],
    );
    let mut stream = |hidden: (Param, Param), out: (Param, Param)| {
        let dense = |g: &mut Graph, x: &str, (w, b): (Param, Param)| {
            g.node(
                "Gemm",
                &layer_of(w),
                &[x, &named(w), &named(b)],
                vec![int("transB", 1)],
            )
        };
        let h = dense(g, &flat, hidden);
        let h = g.node("Relu", &format!("{h}.relu"), &[&h], vec![]);
        dense(g, &h, out)
    };
    use Param::*;
    let v = stream((Value1Weight, Value1Bias), (Value2Weight, Value2Bias));
    let a = stream((Adv1Weight, Adv1Bias), (Adv2Weight, Adv2Bias));
    let mean = g.node(
        "ReduceMean",
        &format!("{p}adv_mean"),
        &[&a],
        vec![ints("axes", &[1]), int("keepdims", 1)],
    );
    let centred = g.node("Sub", &format!("{p}adv_centred"), &[&a, &mean], vec![]);
    g.node_to("Add", &format!("{p}dueling"), &[&v, &centred], vec![], out)
}

/// Nodes and initializers in the order they are added.
#[derive(Default)]
struct Graph {
    nodes: Vec<NodeProto>,
    inits: Vec<TensorProto>,
}

impl Graph {
    /// Adds node `name` whose one output is also called `name`; returns it.
    fn node(
        &mut self,
        op: &str,
        name: &str,
        inputs: &[&str],
        attrs: Vec<AttributeProto>,
    ) -> String {
        self.node_to(op, name, inputs, attrs, name)
    }

    /// Adds node `name` with the one output `output`; returns it.
    fn node_to(
        &mut self,
        op: &str,
        name: &str,
        inputs: &[&str],
        attribute: Vec<AttributeProto>,
        output: &str,
    ) -> String {
        self.nodes.push(NodeProto {
            input: inputs.iter().map(|s| s.to_string()).collect(),
            output: vec![output.to_string()],
            name: Some(name.to_string()),
            op_type: Some(op.to_string()),
            attribute,
            doc_string: None,
            domain: None,
        });
        output.to_string()
    }

    /// Adds a float initializer (little-endian `raw_data`).
    fn initializer(&mut self, name: &str, dims: &[usize], values: &[f32], doc: &str) {
        self.inits.push(TensorProto {
            dims: dims.iter().map(|&d| d as i64).collect(),
            data_type: Some(data_type::FLOAT),
            name: Some(name.to_string()),
            raw_data: Some(values.iter().flat_map(|v| v.to_le_bytes()).collect()),
            doc_string: (!doc.is_empty()).then(|| doc.to_string()),
        });
    }
}

fn int(name: &str, i: i64) -> AttributeProto {
    AttributeProto {
        name: Some(name.into()),
        i: Some(i),
        r#type: Some(attribute_type::INT),
        ..Default::default()
    }
}

fn ints(name: &str, v: &[i64]) -> AttributeProto {
    AttributeProto {
        name: Some(name.into()),
        ints: v.to_vec(),
        r#type: Some(attribute_type::INTS),
        ..Default::default()
    }
}

/// A float tensor `[N, dims...]` with the symbolic batch dimension [`BATCH`].
fn value_info(name: &str, dims: &[usize], doc: &str) -> ValueInfoProto {
    let dim = std::iter::once(DimensionValue::DimParam(BATCH.into()))
        .chain(dims.iter().map(|&d| DimensionValue::DimValue(d as i64)))
        .map(|v| Dimension { value: Some(v) })
        .collect();
    ValueInfoProto {
        name: Some(name.into()),
        r#type: Some(TypeProto {
            tensor_type: Some(TypeProtoTensor {
                elem_type: Some(data_type::FLOAT),
                shape: Some(TensorShapeProto { dim }),
            }),
        }),
        doc_string: Some(doc.into()),
    }
}

#[cfg(test)]
mod tests;
