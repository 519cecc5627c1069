//! Where each parameter lives in the fused learner's flat buffers.
//!
//! The flat order is [`PARAM_NAMES`]'s except that the two streams' hidden
//! layers sit side by side (`value1.weight`, `adv1.weight`, `value1.bias`,
//! `adv1.bias`), so they form one `[1024, flat]` weight and one `[1024]` bias:
//! one product instead of two. Every tensor keeps its PyTorch layout.

use crate::fused::conv::Geom;
use crate::fused::gemm::Prec;
use crate::qnet::{param_shapes, trunk_dims, ObsShape, CONV_LAYERS, HIDDEN, PARAM_NAMES};
use crate::AgentError;

/// [`PARAM_NAMES`] indices in flat-buffer order.
const FLAT_ORDER: [usize; 14] = [0, 1, 2, 3, 4, 5, 6, 10, 7, 11, 8, 9, 12, 13];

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
        for i in FLAT_ORDER {
            let n: usize = shapes[i].iter().product();
            segments[i] = (off, n);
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

    /// The range of parameter `i` ([`PARAM_NAMES`] order).
    pub fn range(&self, i: usize) -> std::ops::Range<usize> {
        let (o, n) = self.segments[i];
        o..o + n
    }

    /// Both streams' hidden weights `[2 * HIDDEN, flat]`.
    pub fn hidden_w(&self) -> std::ops::Range<usize> {
        let o = self.segments[6].0;
        o..o + 2 * HIDDEN * self.flat
    }

    /// Both streams' hidden biases `[2 * HIDDEN]`.
    pub fn hidden_b(&self) -> std::ops::Range<usize> {
        let o = self.segments[7].0;
        o..o + 2 * HIDDEN
    }

    /// Copies per-parameter vectors ([`PARAM_NAMES`] order) into a flat buffer.
    pub fn pack(&self, params: &[Vec<f32>], flat: &mut [f32]) -> Result<(), AgentError> {
        for (i, p) in params.iter().enumerate() {
            let r = self.range(i);
            if p.len() != r.len() {
                return Err(AgentError::Format(format!(
                    "tensor {:?} has {} values, expected {}",
                    PARAM_NAMES[i],
                    p.len(),
                    r.len()
                )));
            }
            flat[r].copy_from_slice(p);
        }
        Ok(())
    }

    /// The per-parameter vectors ([`PARAM_NAMES`] order) of a flat buffer.
    pub fn unpack(&self, flat: &[f32]) -> Vec<Vec<f32>> {
        (0..PARAM_NAMES.len())
            .map(|i| flat[self.range(i)].to_vec())
            .collect()
    }
}
