//! The dueling network's forward and backward on flat parameter buffers.
//!
//! Work is split in two fixed halves (images for the convolutions, hidden
//! units or trunk features for the dense layers) and run with `rayon::join`;
//! the split depends only on the shapes, so results never depend on the
//! number of threads. Every buffer is allocated once per batch size.

use crate::fused::amx::{PackedA, PackedB};
use crate::fused::conv::{bias_relu, col2im, im2col, ColIndex, Geom, Strides};
use crate::fused::gemm::{gemm1, gemm2, gemm_ksplit, half, Mat, MatMut, Prec, Split};
use crate::fused::layout::NetLayout;
use crate::qnet::{Param, HIDDEN};

/// A raw pointer that two threads may share to write disjoint parts of one buffer.
#[derive(Clone, Copy)]
pub(crate) struct Shared(*mut f32, usize);
// SAFETY: users write disjoint elements from each thread (see each call).
unsafe impl Send for Shared {}
unsafe impl Sync for Shared {}

impl Shared {
    pub(crate) fn new(s: &mut [f32]) -> Self {
        Shared(s.as_mut_ptr(), s.len())
    }
    /// # Safety
    /// No other live reference may touch the elements this one writes.
    #[allow(clippy::mut_from_ref)]
    pub(crate) unsafe fn get(&self) -> &mut [f32] {
        std::slice::from_raw_parts_mut(self.0, self.1)
    }
}

/// The two image halves `(b0, nb)` of a batch.
pub(crate) fn halves(b: usize) -> [(usize, usize); 2] {
    let h = b.div_ceil(2);
    [(0, h), (h, b - h)]
}

/// Runs `f(half, b0, nb, scratch)` for both image halves on two threads.
fn par_images<S: Send>(
    b: usize,
    scratch: &mut [S; 2],
    f: impl Fn(usize, usize, usize, &mut S) + Sync,
) {
    let [(b0, n0), (b1, n1)] = halves(b);
    let [s0, s1] = scratch;
    crate::fused::join(|| f(0, b0, n0, s0), || f(1, b1, n1, s1));
}

/// Grows `v` to at least `n` values (never shrinks: no churn across calls).
pub(crate) fn grow(v: &mut Vec<f32>, n: usize) -> &mut [f32] {
    if v.len() < n {
        v.resize(n, 0.0);
    }
    &mut v[..n]
}

/// One thread's scratch for a convolution's columns: f32 chunks (the f32
/// path) or the gathered bf16 operand and its offsets (the bf16 path).
#[derive(Default)]
pub struct Scratch {
    cols: Vec<f32>,
    index: ColIndex,
    packed: PackedB,
    /// The kernels of the (up to two) parameter sets, packed once per call.
    kernels: [PackedA; 2],
}

/// Gathers the bf16 column matrix of images `b0..b0+nb` of `x` (laid out as
/// `st`) and writes `z[:, b0 * P..] = relu(W cols + bias)` for each `(W, bias)`
/// of `sets` (rows of `z` `ld` apart).
#[allow(clippy::too_many_arguments)]
fn conv_forward_bf16(
    g: &Geom,
    x: &[f32],
    st: Strides,
    b0: usize,
    nb: usize,
    sets: &[(&[f32], &[f32], Shared)],
    ld: usize,
    s: &mut Scratch,
) {
    if nb == 0 {
        return;
    }
    let p = g.p();
    assert!(sets.len() <= s.kernels.len(), "at most two parameter sets");
    s.index.build(g, st, b0, nb);
    for ((w, _, _), k) in sets.iter().zip(&mut s.kernels) {
        k.pack(w, g.o, g.ckk());
    }
    let step = l2_chunk(g.ckk());
    for (c0, cols) in s.index.cols.chunks(step).enumerate() {
        let j0 = b0 * p + c0 * step;
        s.packed.gather(x, &s.index.rows, cols);
        for ((_, _, z), k) in sets.iter().zip(&s.kernels) {
            // SAFETY: each caller's half writes only its own images' columns of z.
            let dst = unsafe { z.get().as_mut_ptr().add(j0) };
            unsafe { s.packed.gemm_packed(k, dst, (ld as isize, 1), false) };
        }
    }
    for (_, bias, z) in sets {
        // SAFETY: as above.
        bias_relu(unsafe { z.get() }, ld, bias, b0 * p, (b0 + nb) * p);
    }
}

/// Columns (or depths) per gathered chunk: a packed bf16 operand of about
/// 256 kB against `other` rows, so that it is still in L2 when multiplied.
fn l2_chunk(other: usize) -> usize {
    (128 * 1024 / other.max(1)).max(32) / 32 * 32
}

/// The weight gradient `dW = dz cols^T` (`[O, C*K*K]`) of a convolution of
/// `x` (laid out as `st`) in bf16: each thread gathers the transposed columns
/// of its half of the images (depth = output positions) and multiplies its
/// half of `dz` (rows `bp` apart); the halves are added in a fixed order.
#[allow(clippy::too_many_arguments)]
fn conv_weight_grad_bf16(
    g: &Geom,
    x: &[f32],
    st: Strides,
    b: usize,
    dz: &[f32],
    gw: &mut [f32],
    tmp: &mut [f32],
    scratch: &mut [Scratch; 2],
) {
    let (p, ckk, bp) = (g.p(), g.ckk(), b * g.p());
    let outs = [
        Shared::new(&mut gw[..g.o * ckk]),
        Shared::new(&mut tmp[..g.o * ckk]),
    ];
    par_images(b, scratch, |h, b0, nb, s| {
        // SAFETY: each half writes only its own output buffer.
        let out = unsafe { outs[h].get() };
        if nb == 0 {
            out.fill(0.0);
            return;
        }
        s.index.build(g, st, b0, nb);
        let step = l2_chunk(ckk);
        for (c0, depth) in s.index.cols.chunks(step).enumerate() {
            s.packed.gather(x, depth, &s.index.rows);
            let dz = Mat::rows(&dz[b0 * p + c0 * step..], bp);
            unsafe {
                s.packed
                    .gemm(g.o, dz, out.as_mut_ptr(), (ckk as isize, 1), c0 > 0)
            };
        }
    });
    for (a, t) in gw[..g.o * ckk].iter_mut().zip(&tmp[..g.o * ckk]) {
        *a += t;
    }
}

/// Unrolls images `b0..b0+nb` of conv1's input `x` (`[B, C, H, W]`) a few at
/// a time, so that their columns stay in L2, and calls `f(first image,
/// columns per row, cols)` on each chunk.
fn conv1_chunks(
    g: &Geom,
    x: &[f32],
    b0: usize,
    nb: usize,
    cols: &mut Vec<f32>,
    mut f: impl FnMut(usize, usize, &[f32]),
) {
    let chunk = (256 * 1024 / (g.ckk() * g.p()).max(1)).max(1);
    let cols = grow(cols, g.ckk() * chunk.min(nb) * g.p());
    let mut i = b0;
    while i < b0 + nb {
        let n = chunk.min(b0 + nb - i);
        let ld = n * g.p();
        im2col(g, x, Strides::nchw(g), i, n, cols, ld);
        f(i, ld, cols);
        i += n;
    }
}

/// Activations of one forward pass (kept for the backward).
#[derive(Default)]
pub struct Acts {
    /// ReLU outputs of the three convolutions, `[O, B, OH, OW]`.
    pub a: [Vec<f32>; 3],
    /// Column matrices of conv2 and conv3, f32 path only (`cols[0]` is
    /// unused: conv1's are recomputed; the bf16 path gathers them again).
    pub cols: [Vec<f32>; 3],
    /// Trunk output `[B, flat]`.
    pub flat: Vec<f32>,
    /// Both hidden layers after ReLU `[B, 2 * HIDDEN]`.
    pub h: Vec<f32>,
    /// Value `[B]`, advantages `[B, A]`, Q `[B, A]`.
    pub v: Vec<f32>,
    pub adv: Vec<f32>,
    pub q: Vec<f32>,
}

/// Buffers of the backward pass.
#[derive(Default)]
pub struct Grads {
    dh: Vec<f32>,
    dflat: Vec<f32>,
    /// Gradient of each convolution's output (before the ReLU mask is applied in place).
    dz: [Vec<f32>; 3],
    tmp: Vec<f32>,
    dcols: Vec<f32>,
    part: [Vec<f32>; 2],
    scratch: [Scratch; 2],
}

/// conv1 of `x` (`[B, C, H, W]`) for one or two parameter sets at once: the
/// columns of each chunk of images are unrolled once and multiplied by each
/// set's kernel (the target pass shares the online pass's im2col of s').
pub fn conv1_forward(
    l: &NetLayout,
    params: &[&[f32]],
    x: &[f32],
    b: usize,
    outs: &mut [&mut Acts],
    scratch: &mut [Scratch; 2],
) {
    let g = l.conv[0];
    let (p, ckk, bp) = (g.p(), g.ckk(), b * g.p());
    let outs: Vec<Shared> = outs
        .iter_mut()
        .map(|a| Shared::new(grow(&mut a.a[0], g.o * bp)))
        .collect();
    let wr = l.range(Param::Conv1Weight);
    let br = l.range(Param::Conv1Bias);
    if l.prec == Prec::Bf16Amx {
        let sets: Vec<_> = params
            .iter()
            .zip(&outs)
            .map(|(pr, z)| (&pr[wr.clone()], &pr[br.clone()], *z))
            .collect();
        let st = Strides::nchw(&g);
        par_images(b, scratch, |_, b0, nb, s| {
            conv_forward_bf16(&g, x, st, b0, nb, &sets, bp, s)
        });
        return;
    }
    let run = |b0: usize, nb: usize, cols: &mut Vec<f32>, split: Split| {
        conv1_chunks(&g, x, b0, nb, cols, |i, ld, cols| {
            for (pr, z) in params.iter().zip(&outs) {
                // SAFETY: each half writes only its own images' columns.
                let z = unsafe { z.get() };
                let j0 = i * p;
                unsafe {
                    gemm2(
                        l.prec,
                        g.o,
                        ld,
                        ckk,
                        MatMut::rows(&mut z[j0..], bp),
                        false,
                        Mat::rows(&pr[wr.clone()], ckk),
                        Mat::rows(cols, ld),
                        split,
                    )
                };
                bias_relu(z, bp, &pr[br.clone()], j0, j0 + ld);
            }
        });
    };
    if b == 1 {
        run(0, 1, &mut scratch[0].cols, Split::Rows(half(g.o)));
    } else {
        par_images(b, scratch, |_, b0, nb, s| {
            run(b0, nb, &mut s.cols, Split::None)
        });
    }
}

/// Forward from conv1's output on: conv2, conv3, the trunk flatten, both
/// streams and the dueling combination. Fills `acts.q` (`[B, A]`). `w1`: the
/// hidden weights of `params` prepacked for the bf16 path.
pub fn forward_rest(
    l: &NetLayout,
    params: &[f32],
    w1: Option<&PackedA>,
    b: usize,
    acts: &mut Acts,
    scratch: &mut [Scratch; 2],
) {
    for li in 1..3 {
        let g = l.conv[li];
        let (p, ckk, bp) = (g.p(), g.ckk(), b * g.p());
        let (prev, rest) = acts.a.split_at_mut(li);
        let x = &prev[li - 1][..];
        let z = Shared::new(grow(&mut rest[0], g.o * bp));
        let (pw, pb) = Param::CONVS[li];
        let w = &params[l.range(pw)];
        let bias = &params[l.range(pb)];
        if l.prec == Prec::Bf16Amx {
            let st = Strides::cnhw(&g, b);
            par_images(b, scratch, |_, b0, nb, s| {
                conv_forward_bf16(&g, x, st, b0, nb, &[(w, bias, z)], bp, s)
            });
            continue;
        }
        let cols = Shared::new(grow(&mut acts.cols[li], ckk * bp));
        let run = |b0: usize, nb: usize, split: Split| {
            if nb == 0 {
                return;
            }
            // SAFETY: each half writes only its own images' columns of cols and z.
            let (cols, z) = unsafe { (cols.get(), z.get()) };
            im2col(&g, x, Strides::cnhw(&g, b), b0, nb, &mut cols[b0 * p..], bp);
            unsafe {
                gemm2(
                    l.prec,
                    g.o,
                    nb * p,
                    ckk,
                    MatMut::rows(&mut z[b0 * p..], bp),
                    false,
                    Mat::rows(w, ckk),
                    Mat::rows(&cols[b0 * p..], bp),
                    split,
                )
            };
            bias_relu(z, bp, bias, b0 * p, (b0 + nb) * p);
        };
        if b == 1 {
            run(0, 1, Split::Rows(half(g.o)));
        } else {
            let [(b0, n0), (b1, n1)] = halves(b);
            crate::fused::join(|| run(b0, n0, Split::None), || run(b1, n1, Split::None));
        }
    }
    // Flatten [C, B, P] -> [B, C * P] (candle's and PyTorch's order per sample).
    let g = l.conv[2];
    let p = g.p();
    let flat = grow(&mut acts.flat, b * l.flat);
    let a3 = &acts.a[2];
    for c in 0..g.o {
        for bi in 0..b {
            flat[bi * l.flat + c * p..][..p].copy_from_slice(&a3[(c * b + bi) * p..][..p]);
        }
    }
    let h2 = 2 * HIDDEN;
    let h = grow(&mut acts.h, b * h2);
    match w1 {
        // h^T = W1 flat^T on the prepacked weights, each stream on its thread.
        Some(pw) if l.prec == Prec::Bf16Amx => {
            let hs = Shared::new(h);
            let fl = Mat::trans(flat, l.flat);
            let half = |r0: usize| {
                // SAFETY: the halves write disjoint hidden units of h.
                unsafe {
                    let h = hs.get();
                    pw.gemm(
                        r0,
                        HIDDEN,
                        b,
                        h.as_mut_ptr().add(r0),
                        (1, h2 as isize),
                        false,
                        fl,
                    )
                }
            };
            crate::fused::join(|| half(0), || half(HIDDEN));
        }
        // SAFETY: h does not alias the parameters or flat.
        _ => unsafe {
            gemm2(
                l.prec,
                b,
                h2,
                l.flat,
                MatMut::rows(h, h2),
                false,
                Mat::rows(flat, l.flat),
                Mat::trans(&params[l.hidden_w()], l.flat),
                Split::Cols(HIDDEN),
            )
        },
    }
    let b1 = &params[l.hidden_b()];
    for row in h.chunks_exact_mut(h2) {
        for (v, bb) in row.iter_mut().zip(b1) {
            *v = (*v + bb).max(0.0);
        }
    }
    head(l, params, b, acts);
}

fn dot(a: &[f32], b: &[f32]) -> f32 {
    // Eight lanes so that the compiler vectorises; fixed order (deterministic).
    let mut acc = [0.0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for i in 0..8 {
            acc[i] += x[i] * y[i];
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

/// `x.iter().sum()` in eight lanes (vectorised; a fixed order, so deterministic).
fn sum(x: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let c = x.chunks_exact(8);
    let r = c.remainder().iter().sum::<f32>();
    for v in c {
        for i in 0..8 {
            acc[i] += v[i];
        }
    }
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + r
}

/// The value and advantage outputs and `Q = V + A - mean(A)`.
fn head(l: &NetLayout, params: &[f32], b: usize, acts: &mut Acts) {
    let n = l.n_actions;
    let h2 = 2 * HIDDEN;
    let (wv, bv) = (
        &params[l.range(Param::Value2Weight)],
        params[l.range(Param::Value2Bias)][0],
    );
    let (wa, ba) = (
        &params[l.range(Param::Adv2Weight)],
        &params[l.range(Param::Adv2Bias)],
    );
    let v = grow(&mut acts.v, b);
    let adv = grow(&mut acts.adv, b * n);
    let q = grow(&mut acts.q, b * n);
    for bi in 0..b {
        let hv = &acts.h[bi * h2..bi * h2 + HIDDEN];
        let ha = &acts.h[bi * h2 + HIDDEN..(bi + 1) * h2];
        v[bi] = dot(hv, wv) + bv;
        let row = &mut adv[bi * n..(bi + 1) * n];
        for (j, a) in row.iter_mut().enumerate() {
            *a = dot(ha, &wa[j * HIDDEN..(j + 1) * HIDDEN]) + ba[j];
        }
        let mean = row.iter().sum::<f32>() / n as f32;
        for (qq, a) in q[bi * n..(bi + 1) * n].iter_mut().zip(row.iter()) {
            *qq = (a - mean) + v[bi];
        }
    }
}

/// Full forward of `x` (`[B, C, H, W]`) with one parameter set.
pub fn forward(
    l: &NetLayout,
    params: &[f32],
    w1: Option<&PackedA>,
    x: &[f32],
    b: usize,
    acts: &mut Acts,
    scratch: &mut [Scratch; 2],
) {
    conv1_forward(l, &[params], x, b, &mut [&mut *acts], scratch);
    forward_rest(l, params, w1, b, acts, scratch);
}

/// Backward of the forward that filled `acts` (input `x`), from `dq = dL/dQ`
/// (`[B, A]`) to the gradient of every parameter, written into `grad` (flat
/// layout, overwritten). conv1's input gradient is not computed. Its
/// products take the layout's arithmetic like the forward's: under bf16 the
/// weight gradients gather their transposed columns from the kept
/// activations (and conv1's from `x`) instead of keeping f32 columns. A
/// gradient is a sum of many terms that nearly cancel, so bf16 operands move
/// it by several percent (the forward's rounding alone does as much at init:
/// see `bf16_gradients_stay_close_to_f32_and_its_loss_falls`); the
/// element-wise parts (head, masks, biases) stay f32.
#[allow(clippy::too_many_arguments)]
pub fn backward(
    l: &NetLayout,
    params: &[f32],
    x: &[f32],
    b: usize,
    acts: &Acts,
    dq: &[f32],
    grad: &mut [f32],
    gb: &mut Grads,
) {
    let n = l.n_actions;
    let h2 = 2 * HIDDEN;
    // Dueling head: dV = sum_j dQ, dA = dQ - mean_j dQ.
    let dh = grow(&mut gb.dh, b * h2);
    let (rvw, rvb) = (l.range(Param::Value2Weight), l.range(Param::Value2Bias));
    let (raw, rab) = (l.range(Param::Adv2Weight), l.range(Param::Adv2Bias));
    let (wv, wa) = (&params[rvw.clone()], &params[raw.clone()]);
    grad[rvw.clone()].fill(0.0);
    grad[rvb.clone()].fill(0.0);
    grad[raw.clone()].fill(0.0);
    grad[rab.clone()].fill(0.0);
    for bi in 0..b {
        let dqr = &dq[bi * n..(bi + 1) * n];
        let dv: f32 = dqr.iter().sum();
        let mean = dv / n as f32;
        let hv = &acts.h[bi * h2..bi * h2 + HIDDEN];
        let ha = &acts.h[bi * h2 + HIDDEN..(bi + 1) * h2];
        let dhr = &mut dh[bi * h2..(bi + 1) * h2];
        let (dhv, dha) = dhr.split_at_mut(HIDDEN);
        for ((d, w), hh) in dhv.iter_mut().zip(wv).zip(hv) {
            *d = if *hh > 0.0 { dv * w } else { 0.0 };
        }
        for (g, hh) in grad[rvw.clone()].iter_mut().zip(hv) {
            *g += dv * hh;
        }
        grad[rvb.start] += dv;
        dha.fill(0.0);
        for j in 0..n {
            let da = dqr[j] - mean;
            let wr = &wa[j * HIDDEN..(j + 1) * HIDDEN];
            for (d, w) in dha.iter_mut().zip(wr) {
                *d += da * w;
            }
            let gw = &mut grad[raw.start + j * HIDDEN..raw.start + (j + 1) * HIDDEN];
            for (g, hh) in gw.iter_mut().zip(ha) {
                *g += da * hh;
            }
            grad[rab.start + j] += da;
        }
        for (d, hh) in dha.iter_mut().zip(ha) {
            if *hh <= 0.0 {
                *d = 0.0;
            }
        }
    }
    // Hidden layers: dW1 = dh^T flat, db1 = sum_b dh, dflat = dh W1.
    let hb = l.hidden_b();
    let gbias = &mut grad[hb];
    gbias.fill(0.0);
    for row in dh.chunks_exact(h2) {
        for (g, d) in gbias.iter_mut().zip(row) {
            *g += d;
        }
    }
    let flat = &acts.flat[..b * l.flat];
    // SAFETY: distinct buffers; the halves write disjoint rows/columns.
    unsafe {
        gemm2(
            l.prec,
            h2,
            l.flat,
            b,
            MatMut::rows(&mut grad[l.hidden_w()], l.flat),
            false,
            Mat::trans(dh, h2),
            Mat::rows(flat, l.flat),
            Split::Rows(HIDDEN),
        )
    };
    let dflat = grow(&mut gb.dflat, b * l.flat);
    unsafe {
        gemm2(
            l.prec,
            b,
            l.flat,
            h2,
            MatMut::rows(dflat, l.flat),
            false,
            Mat::rows(dh, h2),
            Mat::rows(&params[l.hidden_w()], l.flat),
            Split::Cols(half(l.flat)),
        )
    };
    // Unflatten into conv3's output gradient, masked by its ReLU.
    let g3 = l.conv[2];
    let p3 = g3.p();
    let dz3 = grow(&mut gb.dz[2], g3.o * b * p3);
    let a3 = &acts.a[2];
    for c in 0..g3.o {
        for bi in 0..b {
            let dst = &mut dz3[(c * b + bi) * p3..][..p3];
            let src = &dflat[bi * l.flat + c * p3..][..p3];
            let act = &a3[(c * b + bi) * p3..][..p3];
            for ((d, s), a) in dst.iter_mut().zip(src).zip(act) {
                *d = if *a > 0.0 { *s } else { 0.0 };
            }
        }
    }
    // conv3 and conv2: weight, bias and input gradients.
    for li in [2usize, 1] {
        let g = l.conv[li];
        let (p, ckk, bp) = (g.p(), g.ckk(), b * g.p());
        let (lo, hi) = gb.dz.split_at_mut(li);
        let dz = &hi[0][..g.o * bp];
        let kc = halves(b)[1].0 * p;
        let (pw, pb) = Param::CONVS[li];
        // The bias follows its weight in the flat buffer.
        debug_assert_eq!(l.range(pw).end, l.range(pb).start);
        let (gw, rest) = grad.split_at_mut(l.range(pw).end);
        let gw = &mut gw[l.range(pw)];
        let tmp = grow(&mut gb.tmp, g.o * ckk);
        if l.prec == Prec::Bf16Amx {
            let st = Strides::cnhw(&g, b);
            let x = &acts.a[li - 1];
            conv_weight_grad_bf16(&g, x, st, b, dz, gw, tmp, &mut gb.scratch);
        } else {
            let cols = &acts.cols[li][..ckk * bp];
            // SAFETY: distinct buffers.
            unsafe {
                gemm_ksplit(
                    l.prec,
                    g.o,
                    ckk,
                    bp,
                    kc,
                    gw,
                    tmp,
                    Mat::rows(dz, bp),
                    Mat::trans(cols, bp),
                )
            };
        }
        let gbias = &mut rest[..g.o];
        for (o, gbv) in gbias.iter_mut().enumerate() {
            *gbv = sum(&dz[o * bp..(o + 1) * bp]);
        }
        // dcols = W^T dz (into a scratch the size of cols), col2im into the
        // previous layer's output gradient, masked by its ReLU.
        let gp = l.conv[li - 1];
        let pp = gp.p();
        let dx = Shared::new(grow(&mut lo[li - 1], gp.o * b * pp));
        let dcols = Shared::new(grow(&mut gb.dcols, ckk * bp));
        let w = &params[l.range(pw)];
        let aprev = &acts.a[li - 1];
        let run = |b0: usize, nb: usize| {
            if nb == 0 {
                return;
            }
            // SAFETY: each half touches only its own images.
            let (dx, dcols) = unsafe { (dx.get(), dcols.get()) };
            unsafe {
                gemm1(
                    l.prec,
                    ckk,
                    nb * p,
                    g.o,
                    MatMut::rows(&mut dcols[b0 * p..], bp),
                    false,
                    Mat::trans(w, ckk),
                    Mat::rows(&dz[b0 * p..], bp),
                )
            };
            let st = Strides::cnhw(&g, b);
            for c in 0..g.c {
                dx[c * st.channel + b0 * pp..][..nb * pp].fill(0.0);
            }
            col2im(&g, &dcols[b0 * p..], bp, b0, nb, dx, st);
            for c in 0..g.c {
                let r = c * st.channel + b0 * pp..c * st.channel + (b0 + nb) * pp;
                for (d, a) in dx[r.clone()].iter_mut().zip(&aprev[r]) {
                    // A select, not a branch: the ReLU pattern is random.
                    *d = if *a > 0.0 { *d } else { 0.0 };
                }
            }
        };
        let [(b0, n0), (b1, n1)] = halves(b);
        crate::fused::join(|| run(b0, n0), || run(b1, n1));
    }
    // conv1: weight and bias gradients only, columns recomputed chunk by chunk.
    let g = l.conv[0];
    let (p, ckk, bp) = (g.p(), g.ckk(), b * g.p());
    let dz1 = &gb.dz[0][..g.o * bp];
    let oc = g.o * ckk;
    if l.prec == Prec::Bf16Amx {
        let tmp = grow(&mut gb.tmp, oc);
        let gw = &mut grad[l.range(Param::Conv1Weight)];
        conv_weight_grad_bf16(&g, x, Strides::nchw(&g), b, dz1, gw, tmp, &mut gb.scratch);
    } else {
        let [c0, c1] = &mut gb.scratch;
        let (c0, c1) = (&mut c0.cols, &mut c1.cols);
        let [q0, q1] = &mut gb.part;
        grow(q0, oc);
        grow(q1, oc);
        let run = |b0: usize, nb: usize, cols: &mut Vec<f32>, part: &mut [f32]| {
            let part = &mut part[..oc];
            if nb == 0 {
                part.fill(0.0);
                return;
            }
            conv1_chunks(&g, x, b0, nb, cols, |i, ld, cols| {
                // SAFETY: distinct buffers.
                unsafe {
                    gemm1(
                        l.prec,
                        g.o,
                        ckk,
                        ld,
                        MatMut::rows(part, ckk),
                        i > b0,
                        Mat::rows(&dz1[i * p..], bp),
                        Mat::trans(cols, ld),
                    )
                };
            });
        };
        let [(b0, n0), (b1, n1)] = halves(b);
        crate::fused::join(|| run(b0, n0, c0, q0), || run(b1, n1, c1, q1));
        let gw = &mut grad[l.range(Param::Conv1Weight)];
        for ((g, a), c) in gw.iter_mut().zip(&gb.part[0][..oc]).zip(&gb.part[1][..oc]) {
            *g = a + c;
        }
    }
    for (o, gbv) in grad[l.range(Param::Conv1Bias)].iter_mut().enumerate() {
        *gbv = sum(&dz1[o * bp..(o + 1) * bp]);
    }
}
