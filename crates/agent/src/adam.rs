//! Adam with global gradient-norm clipping, as one fused loop per parameter.
//!
//! Written out (rather than candle-nn's AdamW) so that its moments can be
//! saved and restored exactly for resume, and so the clip, the moment updates
//! and the parameter step touch each value once. Same update as PyTorch's
//! `torch.optim.Adam` (no weight decay) after `clip_grad_norm_`.

use crate::io::NamedF32;
use crate::AgentError;
use candle_core::{backprop::GradStore, Tensor, Var};

/// Adam state: step count and the first and second moments of every parameter.
pub struct Adam {
    lr: f64,
    beta1: f64,
    beta2: f64,
    eps: f64,
    step: u64,
    m: Vec<Vec<f32>>,
    v: Vec<Vec<f32>>,
    /// For one flat buffer of all parameters (the fused learner): each
    /// parameter's `(offset, len)` in it; `m` and `v` then hold one vector each.
    segments: Option<Vec<(usize, usize)>>,
}

impl Adam {
    /// Zero moments for parameters of the given element counts.
    pub fn new(sizes: &[usize], lr: f64, beta1: f64, beta2: f64, eps: f64) -> Self {
        Self {
            lr,
            beta1,
            beta2,
            eps,
            step: 0,
            m: sizes.iter().map(|n| vec![0.0; *n]).collect(),
            v: sizes.iter().map(|n| vec![0.0; *n]).collect(),
            segments: None,
        }
    }

    /// Zero moments for one flat buffer of `total` values holding the
    /// parameters at `segments` (`(offset, len)` each, in checkpoint order).
    pub fn new_flat(
        segments: Vec<(usize, usize)>,
        total: usize,
        lr: f64,
        beta1: f64,
        beta2: f64,
        eps: f64,
    ) -> Self {
        Self {
            segments: Some(segments),
            ..Self::new(&[total], lr, beta1, beta2, eps)
        }
    }

    /// Moments of parameter `i` (first, second).
    fn moments(&self, i: usize) -> (&[f32], &[f32]) {
        match &self.segments {
            Some(s) => {
                let (o, n) = s[i];
                (&self.m[0][o..o + n], &self.v[0][o..o + n])
            }
            None => (&self.m[i], &self.v[i]),
        }
    }

    fn moments_mut(&mut self, i: usize) -> (&mut [f32], &mut [f32]) {
        match &self.segments {
            Some(s) => {
                let (o, n) = s[i];
                (&mut self.m[0][o..o + n], &mut self.v[0][o..o + n])
            }
            None => (&mut self.m[i], &mut self.v[i]),
        }
    }

    /// The fused step on one flat buffer: clip to global norm `max_norm`
    /// (0 = off), one Adam step; returns the norm before clipping. Both the
    /// norm and the update run in two fixed halves on two threads, and the
    /// norm sums in fixed lanes: the result never depends on the thread count.
    pub fn step_flat(&mut self, p: &mut [f32], g: &[f32], max_norm: f64) -> f64 {
        let h = p.len() / 2;
        let sq = |g: &[f32]| crate::simd::wide(|| sum_squares(g));
        let (a, b) = crate::fused::join(|| sq(&g[..h]), || sq(&g[h..]));
        let norm = (a + b).sqrt();
        let k = self.coefficients(norm, max_norm);
        let (m, v) = (&mut self.m[0], &mut self.v[0]);
        let (p0, p1) = p.split_at_mut(h);
        let (m0, m1) = m.split_at_mut(h);
        let (v0, v1) = v.split_at_mut(h);
        crate::fused::join(
            || crate::simd::wide(|| k.update(p0, &g[..h], m0, v0)),
            || crate::simd::wide(|| k.update(p1, &g[h..], m1, v1)),
        );
        norm
    }

    /// Updates done so far.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// Clips the gradients of `vars` to global L2 norm `max_norm` (0 = off),
    /// applies one Adam step, and returns the norm before clipping. A
    /// parameter without a gradient counts as a zero gradient. On the CPU the
    /// parameters are updated in place (no copies); elsewhere through host vectors.
    pub fn step(
        &mut self,
        vars: &[Var],
        grads: &GradStore,
        max_norm: f64,
    ) -> Result<f64, AgentError> {
        let zeros: Vec<Tensor> = vars
            .iter()
            .filter(|v| grads.get(v.as_tensor()).is_none())
            .map(|v| v.as_tensor().zeros_like())
            .collect::<candle_core::Result<_>>()?;
        let mut zi = zeros.iter();
        let gs: Vec<&Tensor> = vars
            .iter()
            .map(|v| {
                grads
                    .get(v.as_tensor())
                    .unwrap_or_else(|| zi.next().expect("one zero per missing grad"))
            })
            .collect();
        if !vars.iter().all(|v| v.device().is_cpu()) {
            return self.step_host(vars, &gs, max_norm);
        }
        let mut sq = 0.0f64;
        for g in &gs {
            sq += crate::cpu::with_f32(g, |d| {
                Ok(d.iter().map(|x| (*x as f64) * (*x as f64)).sum::<f64>())
            })?;
        }
        let norm = sq.sqrt();
        let k = self.coefficients(norm, max_norm);
        for ((v, g), (m, vv)) in vars
            .iter()
            .zip(&gs)
            .zip(self.m.iter_mut().zip(self.v.iter_mut()))
        {
            let op = AdamOp {
                k,
                m: std::cell::RefCell::new((m.as_mut_slice(), vv.as_mut_slice())),
            };
            let g = g.contiguous()?;
            v.as_tensor().inplace_op2(&g, &op)?;
        }
        Ok(norm)
    }

    fn step_host(
        &mut self,
        vars: &[Var],
        gs: &[&Tensor],
        max_norm: f64,
    ) -> Result<f64, AgentError> {
        let gs = gs
            .iter()
            .map(|g| g.flatten_all()?.to_vec1::<f32>())
            .collect::<candle_core::Result<Vec<_>>>()?;
        let ps = vars
            .iter()
            .map(|v| v.as_tensor().flatten_all()?.to_vec1::<f32>())
            .collect::<candle_core::Result<Vec<_>>>()?;
        let (norm, new) = self.apply(ps, &gs, max_norm);
        for (v, p) in vars.iter().zip(new) {
            v.set(&Tensor::from_vec(p, v.shape(), v.device())?)?;
        }
        Ok(norm)
    }

    /// Advances the step count and returns the fused loop's coefficients.
    fn coefficients(&mut self, norm: f64, max_norm: f64) -> Coeffs {
        let clip = if max_norm > 0.0 && norm > max_norm {
            max_norm / (norm + 1e-6)
        } else {
            1.0
        };
        self.step += 1;
        let t = self.step as i32;
        let bc1 = 1.0 - self.beta1.powi(t);
        let bc2 = 1.0 - self.beta2.powi(t);
        Coeffs {
            clip: clip as f32,
            b1: self.beta1 as f32,
            b2: self.beta2 as f32,
            eps: self.eps as f32,
            step_size: (self.lr / bc1) as f32,
            bc2_sqrt: bc2.sqrt() as f32,
        }
    }

    /// The update on host vectors: returns the pre-clip norm and the new parameters.
    pub fn apply(
        &mut self,
        mut ps: Vec<Vec<f32>>,
        gs: &[Vec<f32>],
        max_norm: f64,
    ) -> (f64, Vec<Vec<f32>>) {
        let norm = gs
            .iter()
            .map(|g| g.iter().map(|x| (*x as f64) * (*x as f64)).sum::<f64>())
            .sum::<f64>()
            .sqrt();
        let k = self.coefficients(norm, max_norm);
        for (((p, g), m), v) in ps
            .iter_mut()
            .zip(gs)
            .zip(self.m.iter_mut())
            .zip(self.v.iter_mut())
        {
            k.update(p, g, m, v);
        }
        (norm, ps)
    }

    /// The moments as named tensors `m.<name>`, `v.<name>` for a checkpoint.
    pub fn named(&self, names: &[&str], shapes: &[Vec<usize>]) -> NamedF32 {
        let mut out = Vec::new();
        for (i, n) in names.iter().enumerate() {
            let (m, v) = self.moments(i);
            out.push((format!("m.{n}"), shapes[i].clone(), m.to_vec()));
            out.push((format!("v.{n}"), shapes[i].clone(), v.to_vec()));
        }
        out
    }

    /// Restores the step count and the moments saved by [`Self::named`].
    pub fn restore(
        &mut self,
        step: u64,
        names: &[&str],
        mut get: impl FnMut(&str) -> Option<Vec<f32>>,
    ) -> Result<(), AgentError> {
        for (i, n) in names.iter().enumerate() {
            let (m, v) = self.moments_mut(i);
            for (which, dst) in [("m", m), ("v", v)] {
                let key = format!("{which}.{n}");
                let d = get(&key).ok_or_else(|| {
                    AgentError::Format(format!("optimizer tensor {key:?} missing"))
                })?;
                if d.len() != dst.len() {
                    return Err(AgentError::Format(format!(
                        "optimizer tensor {key:?} has {} values, expected {}",
                        d.len(),
                        dst.len()
                    )));
                }
                dst.copy_from_slice(&d);
            }
        }
        self.step = step;
        Ok(())
    }
}

/// `sum x^2` in f64 over sixteen fixed lanes (vectorisable, deterministic).
#[inline]
fn sum_squares(g: &[f32]) -> f64 {
    let mut acc = [0.0f64; 16];
    let c = g.chunks_exact(16);
    let r = c.remainder();
    for x in c {
        for i in 0..16 {
            acc[i] += (x[i] as f64) * (x[i] as f64);
        }
    }
    acc.iter().sum::<f64>() + r.iter().map(|x| (*x as f64) * (*x as f64)).sum::<f64>()
}

/// The per-step constants of the fused loop.
#[derive(Clone, Copy)]
struct Coeffs {
    clip: f32,
    b1: f32,
    b2: f32,
    eps: f32,
    step_size: f32,
    bc2_sqrt: f32,
}

impl Coeffs {
    /// One fused pass: clip, both moments, parameter step (PyTorch's formula).
    #[inline]
    fn update(&self, p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32]) {
        let k = *self;
        for (((p, g), m), v) in p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
            let g = g * k.clip;
            *m = k.b1 * *m + (1.0 - k.b1) * g;
            *v = k.b2 * *v + (1.0 - k.b2) * g * g;
            *p -= k.step_size * *m / (v.sqrt() / k.bc2_sqrt + k.eps);
        }
    }
}

/// In-place Adam step of one CPU parameter tensor, given its gradient.
struct AdamOp<'a> {
    k: Coeffs,
    m: std::cell::RefCell<(&'a mut [f32], &'a mut [f32])>,
}

impl candle_core::InplaceOp2 for AdamOp<'_> {
    fn name(&self) -> &'static str {
        "adam-step"
    }
    fn cpu_fwd(
        &self,
        s1: &mut candle_core::CpuStorage,
        l1: &candle_core::Layout,
        s2: &candle_core::CpuStorage,
        l2: &candle_core::Layout,
    ) -> candle_core::Result<()> {
        let g = crate::cpu::slice(s2, l2)?;
        let (candle_core::CpuStorage::F32(p), Some((a, b))) = (s1, l1.contiguous_offsets()) else {
            candle_core::bail!("adam: contiguous f32 parameters only")
        };
        let mut mv = self.m.borrow_mut();
        let (m, v) = &mut *mv;
        if b - a != m.len() || g.len() != m.len() {
            candle_core::bail!(
                "adam: parameter of {} values, moments of {}",
                b - a,
                m.len()
            )
        }
        self.k.update(&mut p[a..b], g, m, v);
        Ok(())
    }
}
