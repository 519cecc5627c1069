//! Fast CPU convolution: im2col/col2im on the `gemm` crate, as a candle
//! custom op with its own backward.
//!
//! candle's CPU convolution (above all its backward, which goes through a
//! transposed convolution) dominates a D3QN update. Here each image of the
//! batch is unrolled into a `[C*KH*KW, OH*OW]` column matrix small enough to
//! stay in L2 (400 KiB for conv1 at 84x84), multiplied by `gemm` (AVX-512 via
//! its `x86-v4` feature, chosen at run time), and the batch is split by hand
//! across the rayon pool (gemm's own threading slows these skinny products).
//! The backward recomputes the columns rather than storing them, and skips
//! the input gradient (col2im) when nobody needs it (the first layer).

use candle_core::{CpuStorage, CustomOp2, Layout, Result, Shape, Tensor};
use gemm::Parallelism;
use rayon::prelude::*;
use std::cell::RefCell;

/// Geometry of one convolution.
#[derive(Clone, Copy, Debug)]
struct Geom {
    b: usize,
    c: usize,
    h: usize,
    w: usize,
    o: usize,
    k: usize,
    s: usize,
    oh: usize,
    ow: usize,
}

impl Geom {
    fn ckk(&self) -> usize {
        self.c * self.k * self.k
    }
    fn p(&self) -> usize {
        self.oh * self.ow
    }
    fn in_len(&self) -> usize {
        self.c * self.h * self.w
    }
    fn out_len(&self) -> usize {
        self.o * self.p()
    }
}

fn geom(x: &[usize], w: &[usize], s: usize) -> Result<Geom> {
    let (&[b, c, h, wd], &[o, c2, k, k2]) = (x, w) else {
        candle_core::bail!("fast conv2d expects 4-d input and kernel, got {x:?} and {w:?}")
    };
    if c != c2 || k != k2 || h < k || wd < k || s == 0 {
        candle_core::bail!("fast conv2d: input {x:?} and kernel {w:?} (stride {s}) do not fit")
    }
    Ok(Geom {
        b,
        c,
        h,
        w: wd,
        o,
        k,
        s,
        oh: (h - k) / s + 1,
        ow: (wd - k) / s + 1,
    })
}

thread_local! {
    /// Per-thread column buffer, reused across calls (no allocation churn).
    static COLS: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
}

fn with_cols<R>(len: usize, f: impl FnOnce(&mut [f32]) -> R) -> R {
    COLS.with(|c| {
        let mut c = c.borrow_mut();
        if c.len() < len {
            c.resize(len, 0.0);
        }
        f(&mut c[..len])
    })
}

/// Unrolls one image `[C, H, W]` into `cols: [C*K*K, OH*OW]`.
fn im2col(g: &Geom, x: &[f32], cols: &mut [f32]) {
    let p = g.p();
    for c in 0..g.c {
        let plane = &x[c * g.h * g.w..(c + 1) * g.h * g.w];
        for ki in 0..g.k {
            for kj in 0..g.k {
                let row = &mut cols[((c * g.k + ki) * g.k + kj) * p..][..p];
                for oi in 0..g.oh {
                    let src = &plane[(oi * g.s + ki) * g.w + kj..];
                    let dst = &mut row[oi * g.ow..(oi + 1) * g.ow];
                    if g.s == 1 {
                        dst.copy_from_slice(&src[..g.ow]);
                    } else {
                        for (oj, d) in dst.iter_mut().enumerate() {
                            *d = src[oj * g.s];
                        }
                    }
                }
            }
        }
    }
}

/// Adds the columns `[C*K*K, OH*OW]` back into an image gradient `[C, H, W]`.
fn col2im(g: &Geom, cols: &[f32], dx: &mut [f32]) {
    let p = g.p();
    for c in 0..g.c {
        let plane = &mut dx[c * g.h * g.w..(c + 1) * g.h * g.w];
        for ki in 0..g.k {
            for kj in 0..g.k {
                let row = &cols[((c * g.k + ki) * g.k + kj) * p..][..p];
                for oi in 0..g.oh {
                    let base = (oi * g.s + ki) * g.w + kj;
                    let src = &row[oi * g.ow..(oi + 1) * g.ow];
                    for (oj, v) in src.iter().enumerate() {
                        plane[base + oj * g.s] += v;
                    }
                }
            }
        }
    }
}

/// `dst[m x n] (row-major, leading dim ldd) (+)= lhs * rhs` with explicit strides.
#[allow(clippy::too_many_arguments)]
fn matmul(
    m: usize,
    n: usize,
    k: usize,
    dst: &mut [f32],
    accumulate: bool,
    lhs: &[f32],
    (lhs_rs, lhs_cs): (isize, isize),
    rhs: &[f32],
    (rhs_rs, rhs_cs): (isize, isize),
    par: Parallelism,
) {
    debug_assert!(dst.len() >= m * n);
    // SAFETY: the slices cover every index the strides reach (checked by the
    // callers' shapes); dst does not alias lhs or rhs.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            n as isize,
            accumulate,
            lhs.as_ptr(),
            lhs_cs,
            lhs_rs,
            rhs.as_ptr(),
            rhs_cs,
            rhs_rs,
            1.0,
            1.0,
            false,
            false,
            false,
            par,
        )
    }
}

/// Threads to split the batch over, and gemm's own parallelism for the rest.
fn split(batch: usize) -> (usize, Parallelism) {
    let t = rayon::current_num_threads().max(1);
    if batch >= t {
        (t, Parallelism::None)
    } else {
        (
            1,
            if t > 1 {
                Parallelism::Rayon(t)
            } else {
                Parallelism::None
            },
        )
    }
}

/// Forward: `y[b] = W * im2col(x[b])` for every image.
fn forward(g: &Geom, x: &[f32], w: &[f32]) -> Vec<f32> {
    let mut y = vec![0.0f32; g.b * g.out_len()];
    let (t, par) = split(g.b);
    let per = g.b.div_ceil(t);
    let (ckk, p) = (g.ckk(), g.p());
    y.par_chunks_mut(per * g.out_len())
        .enumerate()
        .for_each(|(ci, ys)| {
            with_cols(ckk * p, |cols| {
                for (j, yb) in ys.chunks_mut(g.out_len()).enumerate() {
                    let b = ci * per + j;
                    im2col(g, &x[b * g.in_len()..(b + 1) * g.in_len()], cols);
                    matmul(
                        g.o,
                        p,
                        ckk,
                        yb,
                        false,
                        w,
                        (ckk as isize, 1),
                        cols,
                        (p as isize, 1),
                        par,
                    );
                }
            })
        });
    y
}

/// Backward: the kernel gradient, and the input gradient when asked for.
fn backward(
    g: &Geom,
    x: &[f32],
    w: &[f32],
    dy: &[f32],
    want_dx: bool,
) -> (Option<Vec<f32>>, Vec<f32>) {
    let (t, par) = split(g.b);
    let per = g.b.div_ceil(t);
    let (ckk, p) = (g.ckk(), g.p());
    let mut dx = if want_dx {
        vec![0.0f32; g.b * g.in_len()]
    } else {
        Vec::new()
    };
    let mut dw_parts = vec![0.0f32; t * g.o * ckk];
    let dx_chunks: Vec<Option<&mut [f32]>> = if want_dx {
        dx.chunks_mut(per * g.in_len()).map(Some).collect()
    } else {
        (0..t).map(|_| None).collect()
    };
    dw_parts
        .par_chunks_mut(g.o * ckk)
        .zip(dx_chunks.into_par_iter())
        .enumerate()
        .for_each(|(ci, (dw, mut dxs))| {
            with_cols(ckk * p, |cols| {
                let lo = ci * per;
                let hi = ((ci + 1) * per).min(g.b);
                for b in lo..hi {
                    let dyb = &dy[b * g.out_len()..(b + 1) * g.out_len()];
                    im2col(g, &x[b * g.in_len()..(b + 1) * g.in_len()], cols);
                    // dW += dY_b [O, P] * cols^T [P, CKK]
                    matmul(
                        g.o,
                        ckk,
                        p,
                        dw,
                        b > lo,
                        dyb,
                        (p as isize, 1),
                        cols,
                        (1, p as isize),
                        par,
                    );
                    if let Some(dxs) = dxs.as_deref_mut() {
                        // dcols = W^T [CKK, O] * dY_b [O, P]
                        matmul(
                            ckk,
                            p,
                            g.o,
                            cols,
                            false,
                            w,
                            (1, ckk as isize),
                            dyb,
                            (p as isize, 1),
                            par,
                        );
                        let j = b - lo;
                        col2im(g, cols, &mut dxs[j * g.in_len()..(j + 1) * g.in_len()]);
                    }
                }
            })
        });
    let mut dw = dw_parts[..g.o * ckk].to_vec();
    for part in dw_parts.chunks(g.o * ckk).skip(1) {
        for (a, b) in dw.iter_mut().zip(part) {
            *a += b;
        }
    }
    // Chunks past the batch (t > b) contributed zeros; nothing to undo.
    (want_dx.then_some(dx), dw)
}

struct FastConv {
    stride: usize,
    needs_input_grad: bool,
}

impl CustomOp2 for FastConv {
    fn name(&self) -> &'static str {
        "fast-conv2d"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let g = geom(l1.dims(), l2.dims(), self.stride)?;
        let y = forward(&g, crate::cpu::slice(s1, l1)?, crate::cpu::slice(s2, l2)?);
        Ok((CpuStorage::F32(y), Shape::from((g.b, g.o, g.oh, g.ow))))
    }

    fn bwd(
        &self,
        x: &Tensor,
        w: &Tensor,
        _res: &Tensor,
        dy: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let g = geom(x.dims(), w.dims(), self.stride)?;
        let (dx, dw) = crate::cpu::with_f32(x, |xs| {
            crate::cpu::with_f32(w, |ws| {
                crate::cpu::with_f32(dy, |dys| {
                    Ok(backward(&g, xs, ws, dys, self.needs_input_grad))
                })
            })
        })?;
        let dx = dx
            .map(|d| Tensor::from_vec(d, x.dims(), x.device()))
            .transpose()?;
        Ok((dx, Some(Tensor::from_vec(dw, w.dims(), w.device())?)))
    }
}

/// Valid convolution `x: [B, C, H, W]` with `w: [O, C, K, K]` at `stride`, on
/// the CPU. With `needs_input_grad = false` the backward returns no gradient
/// for `x` (and skips computing it).
pub fn conv2d(x: &Tensor, w: &Tensor, stride: usize, needs_input_grad: bool) -> Result<Tensor> {
    if !x.device().is_cpu() {
        return x.conv2d(w, 0, stride, 1, 1);
    }
    let x = x.contiguous()?;
    let w = w.contiguous()?;
    x.apply_op2(
        &w,
        FastConv {
            stride,
            needs_input_grad,
        },
    )
}
