//! Where each parameter lives in the fused learner's flat buffers.
//!
//! The flat order is [`PARAM_NAMES`]'s except that the two streams' hidden
//! layers sit side by side (`value1.weight`, `adv1.weight`, `value1.bias`,
//! `adv1.bias`), so they form one `[1024, flat]` weight and one `[1024]` bias:
//! one product instead of two. Every tensor keeps its PyTorch layout.

use crate::fused::conv::Geom;
use crate::fused::gemm::Prec;
use crate::qnet::{param_shapes, trunk_dims, ObsShape, Param, CONV_LAYERS, HIDDEN, PARAM_NAMES};
use crate::AgentError;

/// The parameters in flat-buffer order.
const FLAT_ORDER: [Param; 14] = {
    use Param::*;
    [
        Conv1Weight,
        Conv1Bias,
        Conv2Weight,
        Conv2Bias,
        Conv3Weight,
        Conv3Bias,
        Value1Weight,
        Adv1Weight,
        Value1Bias,
        Adv1Bias,
        Value2Weight,
        Value2Bias,
        Adv2Weight,
        Adv2Bias,
    ]
};

/// The network's dimensions and the offset of every parameter.
#[derive(Clone, Debug)]
pub struct NetLayout {
    pub shape: ObsShape,
    pub n_actions: usize,
    pub conv: [Geom; 3],
    /// Trunk output per sample (`64 * OH3 * OW3`).
    pub flat: usize,
    /// Shapes in [`PARAM_NAMES`] order.
    pub shapes: Vec<Vec<usize>>,
    /// `(offset, len)` in the flat buffer, in [`PARAM_NAMES`] order.
    pub segments: Vec<(usize, usize)>,
    /// Values in the flat buffer.
    pub total: usize,
    /// Arithmetic of the products.
    pub prec: Prec,
}

impl NetLayout {
    pub fn new(shape: ObsShape, n_actions: usize) -> Result<Self, AgentError> {
        crate::qnet::check_network(shape, n_actions).map_err(AgentError::Config)?;
        let shapes =
            param_shapes(shape, n_actions).map_err(|e| AgentError::Config(e.to_string()))?;
        let (flat, _) = trunk_dims(shape).map_err(|e| AgentError::Config(e.to_string()))?;
        let mut segments = vec![(0, 0); PARAM_NAMES.len()];
        let mut off = 0;
        for p in FLAT_ORDER {
            let n: usize = shapes[p.index()].iter().product();
            segments[p.index()] = (off, n);
            off += n;
        }
        let (mut c, mut h, mut w) = (shape.frames, shape.height, shape.width);
        let conv = CONV_LAYERS.map(|(o, k, s)| {
            let g = Geom::new(c, h, w, o, k, s);
            (c, h, w) = (o, g.oh, g.ow);
            g
        });
        Ok(Self {
            shape,
            n_actions,
            conv,
            flat,
            shapes,
            segments,
            total: off,
            prec: Prec::F32,
        })
    }

    /// Where parameter `p` lies in the flat buffer.
    pub fn range(&self, p: Param) -> std::ops::Range<usize> {
        let (o, n) = self.segments[p.index()];
        o..o + n
    }

    /// Both streams' hidden weights `[2 * HIDDEN, flat]` (`value1.weight`
    /// then `adv1.weight`).
    pub fn hidden_w(&self) -> std::ops::Range<usize> {
        let o = self.range(Param::Value1Weight).start;
        o..o + 2 * HIDDEN * self.flat
    }

    /// Both streams' hidden biases `[2 * HIDDEN]` (`value1.bias` then `adv1.bias`).
    pub fn hidden_b(&self) -> std::ops::Range<usize> {
        let o = self.range(Param::Value1Bias).start;
        o..o + 2 * HIDDEN
    }

    /// Copies per-parameter vectors ([`PARAM_NAMES`] order) into a flat buffer.
    pub fn pack(&self, params: &[Vec<f32>], flat: &mut [f32]) -> Result<(), AgentError> {
        if params.len() != Param::ALL.len() {
            return Err(AgentError::Format(format!(
                "{} tensors, expected {}",
                params.len(),
                Param::ALL.len()
            )));
        }
        for (p, v) in Param::ALL.into_iter().zip(params) {
            let r = self.range(p);
            if v.len() != r.len() {
                return Err(AgentError::Format(format!(
                    "tensor {:?} has {} values, expected {}",
                    p.name(),
                    v.len(),
                    r.len()
                )));
            }
            flat[r].copy_from_slice(v);
        }
        Ok(())
    }

    /// The per-parameter vectors ([`PARAM_NAMES`] order) of a flat buffer.
    pub fn unpack(&self, flat: &[f32]) -> Vec<Vec<f32>> {
        Param::ALL
            .into_iter()
            .map(|p| flat[self.range(p)].to_vec())
            .collect()
    }
}
