//! The dueling Q-network (Nature-DQN trunk, Xie et al.'s D3QN head).
//!
//! `conv 32 8x8/4 -> conv 64 4x4/2 -> conv 64 3x3/1` (ReLU after each), then
//! two streams `flat -> 512 -> 1` (value) and `flat -> 512 -> |A|`
//! (advantage), combined as `Q = V + A - mean(A)`.

use crate::conv::conv2d;
use crate::AgentError;
use candle_core::{Device, Result, Tensor, Var};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Shape of one observation: `frames` stacked single-channel `height x width` images.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ObsShape {
    pub frames: usize,
    pub height: usize,
    pub width: usize,
}

impl ObsShape {
    /// Values in one observation (`frames * height * width`).
    // A shape, not a container: there is no empty one to ask about.
    #[allow(clippy::len_without_is_empty)]
    pub fn len(&self) -> usize {
        self.frames * self.height * self.width
    }
    /// Bytes of one frame.
    pub fn frame_len(&self) -> usize {
        self.height * self.width
    }
}

/// `(out_channels, kernel, stride)` of the three convolutions.
pub const CONV_LAYERS: [(usize, usize, usize); 3] = [(32, 8, 4), (64, 4, 2), (64, 3, 1)];
/// Width of the hidden layer of each stream.
pub const HIDDEN: usize = 512;

/// The smallest observation side the trunk takes (8x8/4, 4x4/2, 3x3/1).
pub const MIN_SIDE: usize = 36;
/// The most parameters one network may have: 2^28 f32 values, 1 GiB. The
/// learner keeps about six buffers that size (online, target, gradients,
/// two Adam moments, the packed copy), so this is what a 24 GiB machine can
/// hold with room for the replay buffer; Nature-DQN at 84x84 has 1.7M.
pub const MAX_PARAMS: usize = 1 << 28;

/// Checks that a network for `shape` and `n_actions` can be built and
/// afforded, before anything is allocated; returns its parameter count.
/// The error says which size is wrong and the limit (sizes come from
/// configs and policy files, so they are user input).
pub fn check_network(shape: ObsShape, n_actions: usize) -> std::result::Result<usize, String> {
    let ObsShape {
        frames,
        height,
        width,
    } = shape;
    if frames == 0 || n_actions == 0 {
        return Err(format!(
            "observation {frames}x{height}x{width} with {n_actions} actions: expected at least 1 frame and 1 action"
        ));
    }
    if height < MIN_SIDE || width < MIN_SIDE {
        return Err(format!(
            "observation {frames}x{height}x{width} is too small for the Nature-DQN trunk: expected height and width of at least {MIN_SIDE}"
        ));
    }
    let too_big = || {
        format!(
            "observation {frames}x{height}x{width} with {n_actions} actions needs a network of more than {MAX_PARAMS} parameters (1 GiB of f32), the most this program builds"
        )
    };
    let (mut h, mut w, mut c) = (height, width, frames);
    let mut params = 0usize;
    for (o, k, s) in CONV_LAYERS {
        h = conv_out(h, k, s);
        w = conv_out(w, k, s);
        let conv = c
            .checked_mul(k * k * o)
            .and_then(|v| v.checked_add(o))
            .ok_or_else(too_big)?;
        params = params.checked_add(conv).ok_or_else(too_big)?;
        c = o;
    }
    let flat = c
        .checked_mul(h)
        .and_then(|v| v.checked_mul(w))
        .ok_or_else(too_big)?;
    for out in [1, n_actions] {
        let stream = flat
            .checked_mul(HIDDEN)
            .and_then(|v| v.checked_add(HIDDEN))
            .and_then(|v| v.checked_add(out.checked_mul(HIDDEN)?))
            .and_then(|v| v.checked_add(out))
            .ok_or_else(too_big)?;
        params = params.checked_add(stream).ok_or_else(too_big)?;
    }
    if params > MAX_PARAMS {
        return Err(too_big());
    }
    Ok(params)
}

/// Output spatial size of a valid convolution.
pub fn conv_out(size: usize, kernel: usize, stride: usize) -> usize {
    (size - kernel) / stride + 1
}

/// Declares [`Param`], [`Param::ALL`] and [`PARAM_NAMES`] from one list, so
/// that the three cannot disagree on the order.
macro_rules! params {
    ($($param:ident = $name:literal,)*) => {
        /// The network's parameters by name. The discriminant is the
        /// parameter's index in every per-parameter list ([`PARAM_NAMES`],
        /// [`QNetwork::vars`], `Learner::params`, checkpoints), so that code
        /// says which tensor it means rather than `p[6]`.
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        pub enum Param {
            $($param,)*
        }

        impl Param {
            /// Every parameter, in index order.
            pub const ALL: [Param; 14] = [$(Param::$param,)*];
        }

        /// Names of the parameters (in files), in [`Param`] order (that of
        /// [`QNetwork::vars`]).
        pub const PARAM_NAMES: [&str; 14] = [$($name,)*];
    };
}

params! {
    Conv1Weight = "conv1.weight",
    Conv1Bias = "conv1.bias",
    Conv2Weight = "conv2.weight",
    Conv2Bias = "conv2.bias",
    Conv3Weight = "conv3.weight",
    Conv3Bias = "conv3.bias",
    Value1Weight = "value1.weight",
    Value1Bias = "value1.bias",
    Value2Weight = "value2.weight",
    Value2Bias = "value2.bias",
    Adv1Weight = "adv1.weight",
    Adv1Bias = "adv1.bias",
    Adv2Weight = "adv2.weight",
    Adv2Bias = "adv2.bias",
}

impl Param {
    /// `(weight, bias)` of each convolution of [`CONV_LAYERS`].
    pub const CONVS: [(Param, Param); 3] = [
        (Param::Conv1Weight, Param::Conv1Bias),
        (Param::Conv2Weight, Param::Conv2Bias),
        (Param::Conv3Weight, Param::Conv3Bias),
    ];

    /// The index in per-parameter lists.
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The name in files (`conv1.weight`, ...).
    pub const fn name(self) -> &'static str {
        PARAM_NAMES[self as usize]
    }
}

/// The parameters' shapes (PyTorch layout: conv `[O, C, KH, KW]`, linear `[out, in]`).
pub fn param_shapes(shape: ObsShape, n_actions: usize) -> Result<Vec<Vec<usize>>> {
    let (flat, _) = trunk_dims(shape)?;
    let mut v = Vec::new();
    let mut c = shape.frames;
    for (o, k, _) in CONV_LAYERS {
        v.push(vec![o, c, k, k]);
        v.push(vec![o]);
        c = o;
    }
    for out in [1, n_actions] {
        v.push(vec![HIDDEN, flat]);
        v.push(vec![HIDDEN]);
        v.push(vec![out, HIDDEN]);
        v.push(vec![out]);
    }
    // Reorder to PARAM_NAMES: value1, value2, adv1, adv2 already in that order.
    Ok(v)
}

/// Flattened trunk output size and the final spatial size, or an error
/// naming the too-small input.
pub fn trunk_dims(shape: ObsShape) -> Result<(usize, (usize, usize))> {
    let (mut h, mut w) = (shape.height, shape.width);
    for (_, k, s) in CONV_LAYERS {
        if h < k || w < k {
            candle_core::bail!(
                "observation {}x{}x{} is too small for the Nature-DQN trunk: expected height and width of at least 36",
                shape.frames,
                shape.height,
                shape.width
            );
        }
        h = conv_out(h, k, s);
        w = conv_out(w, k, s);
    }
    Ok((CONV_LAYERS[2].0 * h * w, (h, w)))
}

/// `Q = V + A - mean(A)` for `v: [B, 1]`, `a: [B, |A|]`.
pub fn dueling_combine(v: &Tensor, a: &Tensor) -> Result<Tensor> {
    let mean = a.mean_keepdim(1)?;
    a.broadcast_sub(&mean)?.broadcast_add(v)
}

/// The online or target network of the candle learner (the reference); it
/// also draws every learner's initial weights.
pub struct QNetwork {
    vars: Vec<Var>,
    shape: ObsShape,
    n_actions: usize,
}

impl QNetwork {
    /// A freshly initialised network (PyTorch's default init, U(-1/sqrt(fan_in),
    /// 1/sqrt(fan_in)) for weights and biases), drawn from `rng` so the same
    /// seed gives the same weights.
    pub fn new(
        shape: ObsShape,
        n_actions: usize,
        device: &Device,
        rng: &mut ChaCha8Rng,
    ) -> std::result::Result<Self, AgentError> {
        if n_actions == 0 {
            return Err(AgentError::Config(
                "n_actions = 0: expected at least 1 action".into(),
            ));
        }
        if shape.frames == 0 {
            return Err(AgentError::Config(
                "observation frames = 0: expected at least 1".into(),
            ));
        }
        let shapes =
            param_shapes(shape, n_actions).map_err(|e| AgentError::Config(e.to_string()))?;
        let mut vars = Vec::with_capacity(shapes.len());
        for pair in shapes.chunks(2) {
            let fan_in: usize = pair[0][1..].iter().product();
            let bound = 1.0 / (fan_in as f32).sqrt();
            for s in pair {
                let n: usize = s.iter().product();
                let data: Vec<f32> = (0..n).map(|_| rng.gen_range(-bound..bound)).collect();
                vars.push(Var::from_vec(data, s.clone(), device)?);
            }
        }
        Ok(Self {
            vars,
            shape,
            n_actions,
        })
    }

    /// The parameters, in the order of [`PARAM_NAMES`].
    pub fn vars(&self) -> &[Var] {
        &self.vars
    }
    pub fn shape(&self) -> ObsShape {
        self.shape
    }
    pub fn n_actions(&self) -> usize {
        self.n_actions
    }
    pub fn device(&self) -> &Device {
        self.vars[0].device()
    }

    /// One parameter.
    pub fn var(&self, p: Param) -> &Var {
        &self.vars[p.index()]
    }

    /// Value `[B, 1]` and advantage `[B, |A|]` streams for `x: [B, k, H, W]`.
    pub fn streams(&self, x: &Tensor) -> Result<(Tensor, Tensor)> {
        use Param::*;
        let p = |q| self.var(q);
        let mut h = x.clone();
        for ((w, b), (_, _, s)) in Param::CONVS.into_iter().zip(CONV_LAYERS) {
            h = conv2d(&h, p(w), p(b), s)?.relu()?;
        }
        let flat = h.flatten_from(1)?;
        // Both streams: hidden layer, ReLU, output layer.
        let stream = |w1, b1, w2, b2| {
            let lin = |x: &Tensor, w, b| x.matmul(&p(w).t()?)?.broadcast_add(p(b));
            lin(&lin(&flat, w1, b1)?.relu()?, w2, b2)
        };
        let v = stream(Value1Weight, Value1Bias, Value2Weight, Value2Bias)?;
        let a = stream(Adv1Weight, Adv1Bias, Adv2Weight, Adv2Bias)?;
        Ok((v, a))
    }

    /// Q-values `[B, |A|]` for `x: [B, k, H, W]` (f32 in `[0, 1]`).
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let (v, a) = self.streams(x)?;
        dueling_combine(&v, &a)
    }

    /// Q-values of one observation given as f32 values in `[0, 1]`.
    pub fn q_values(&self, obs: &[f32]) -> Result<Vec<f32>> {
        let s = self.shape;
        let x = Tensor::from_slice(obs, (1, s.frames, s.height, s.width), self.device())?;
        self.forward(&x)?.squeeze(0)?.to_vec1()
    }

    /// Copies all parameters of `other` (same shapes) into this network.
    pub fn copy_from(&self, other: &QNetwork) -> Result<()> {
        for (d, s) in self.vars.iter().zip(other.vars.iter()) {
            d.set(s.as_tensor())?;
        }
        Ok(())
    }

    /// `self <- tau * other + (1 - tau) * self`.
    pub fn soft_update_from(&self, other: &QNetwork, tau: f64) -> Result<()> {
        for (d, s) in self.vars.iter().zip(other.vars.iter()) {
            let mixed = ((s.as_tensor() * tau)? + (d.as_tensor() * (1.0 - tau))?)?;
            d.set(&mixed)?;
        }
        Ok(())
    }

    /// The parameters on the host, in [`PARAM_NAMES`] order.
    pub fn host_params(&self) -> Result<Vec<Vec<f32>>> {
        self.vars
            .iter()
            .map(|v| v.as_tensor().flatten_all()?.to_vec1::<f32>())
            .collect()
    }

    /// Sets the parameters from host vectors ([`PARAM_NAMES`] order), checking sizes.
    pub fn set_host_params(&self, p: &[Vec<f32>]) -> std::result::Result<(), AgentError> {
        if p.len() != self.vars.len() {
            return Err(AgentError::Format(format!(
                "{} tensors, expected {}",
                p.len(),
                self.vars.len()
            )));
        }
        for ((n, v), d) in PARAM_NAMES.iter().zip(&self.vars).zip(p) {
            if d.len() != v.elem_count() {
                return Err(AgentError::Format(format!(
                    "tensor {n:?} has {} values, expected {}",
                    d.len(),
                    v.elem_count()
                )));
            }
            v.set(&Tensor::from_slice(d, v.shape(), v.device())?)?;
        }
        Ok(())
    }
}
