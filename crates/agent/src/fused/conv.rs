//! Convolution as im2col/col2im around the gemm seam.
//!
//! Activations are kept channel-major over the batch, `[C, B, H, W]`, so that a
//! whole layer (or any run of images) is one product
//! `z[O, b*P] = W[O, C*K*K] * cols[C*K*K, b*P]`, and a run of images is a
//! column range of it. The observation itself arrives `[B, C, H, W]`; im2col
//! reads either layout through [`Strides`].

/// Geometry of one valid (unpadded) square-kernel convolution.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Geom {
    pub c: usize,
    pub h: usize,
    pub w: usize,
    pub o: usize,
    pub k: usize,
    pub s: usize,
    pub oh: usize,
    pub ow: usize,
}

impl Geom {
    pub fn new(c: usize, h: usize, w: usize, o: usize, k: usize, s: usize) -> Self {
        assert!(h >= k && w >= k && s > 0, "conv {h}x{w} with kernel {k}");
        Geom {
            c,
            h,
            w,
            o,
            k,
            s,
            oh: crate::qnet::conv_out(h, k, s),
            ow: crate::qnet::conv_out(w, k, s),
        }
    }
    /// Output positions per image.
    pub fn p(&self) -> usize {
        self.oh * self.ow
    }
    /// Rows of the column matrix (`C*K*K`).
    pub fn ckk(&self) -> usize {
        self.c * self.k * self.k
    }
    /// Values of one input plane.
    pub fn plane(&self) -> usize {
        self.h * self.w
    }
}

/// Where image `b`, channel `c` of an input starts: `b * image + c * channel`.
#[derive(Clone, Copy, Debug)]
pub struct Strides {
    pub image: usize,
    pub channel: usize,
}

impl Strides {
    /// `[B, C, H, W]` (the observation).
    pub fn nchw(g: &Geom) -> Self {
        Strides {
            image: g.c * g.plane(),
            channel: g.plane(),
        }
    }
    /// `[C, B, H, W]` of a batch of `b` (hidden activations).
    pub fn cnhw(g: &Geom, b: usize) -> Self {
        Strides {
            image: g.plane(),
            channel: b * g.plane(),
        }
    }
}

/// Unrolls images `b0..b0+nb` of `x` into `cols` (row `(c, ki, kj)`, column
/// `(image - b0) * P + position`, rows `ld` apart).
pub fn im2col(g: &Geom, x: &[f32], st: Strides, b0: usize, nb: usize, cols: &mut [f32], ld: usize) {
    let p = g.p();
    for c in 0..g.c {
        for ki in 0..g.k {
            for kj in 0..g.k {
                let row = &mut cols[((c * g.k + ki) * g.k + kj) * ld..][..nb * p];
                for bi in 0..nb {
                    let plane = &x[(b0 + bi) * st.image + c * st.channel..][..g.plane()];
                    for oi in 0..g.oh {
                        let src = &plane[(oi * g.s + ki) * g.w + kj..];
                        let dst = &mut row[bi * p + oi * g.ow..][..g.ow];
                        if g.s == 1 {
                            dst.copy_from_slice(&src[..g.ow]);
                        } else {
                            let src = &src[..(g.ow - 1) * g.s + 1];
                            for (oj, d) in dst.iter_mut().enumerate() {
                                // SAFETY: oj * s <= (ow - 1) * s < src.len().
                                *d = unsafe { *src.get_unchecked(oj * g.s) };
                            }
                        }
                    }
                }
            }
        }
    }
}

/// [`im2col`]'s matrix as offsets into its input: element `(r, j)` is
/// `x[rows[r] + cols[j]]`. The bf16 path gathers straight from these (see
/// [`crate::fused::amx::PackedB`]) instead of writing the columns.
#[derive(Default)]
pub struct ColIndex {
    /// One offset per kernel tap `(c, ki, kj)`.
    pub rows: Vec<i32>,
    /// One offset per output position of images `b0..b0+nb`.
    pub cols: Vec<i32>,
}

impl ColIndex {
    /// The offsets of images `b0..b0+nb` of an input laid out as `st` says.
    pub fn build(&mut self, g: &Geom, st: Strides, b0: usize, nb: usize) {
        self.rows.clear();
        for c in 0..g.c {
            for ki in 0..g.k {
                for kj in 0..g.k {
                    self.rows.push((c * st.channel + ki * g.w + kj) as i32);
                }
            }
        }
        self.cols.clear();
        for bi in b0..b0 + nb {
            for oi in 0..g.oh {
                for oj in 0..g.ow {
                    self.cols
                        .push((bi * st.image + (oi * g.w + oj) * g.s) as i32);
                }
            }
        }
    }
}

/// Adds column gradients (layout of [`im2col`]) back into images `b0..b0+nb` of `dx`.
pub fn col2im(
    g: &Geom,
    cols: &[f32],
    ld: usize,
    b0: usize,
    nb: usize,
    dx: &mut [f32],
    st: Strides,
) {
    let p = g.p();
    for c in 0..g.c {
        for ki in 0..g.k {
            for kj in 0..g.k {
                let row = &cols[((c * g.k + ki) * g.k + kj) * ld..][..nb * p];
                for bi in 0..nb {
                    let plane = &mut dx[(b0 + bi) * st.image + c * st.channel..][..g.plane()];
                    for oi in 0..g.oh {
                        let base = (oi * g.s + ki) * g.w + kj;
                        let src = &row[bi * p + oi * g.ow..][..g.ow];
                        if g.s == 1 {
                            for (d, v) in plane[base..base + g.ow].iter_mut().zip(src) {
                                *d += v;
                            }
                        } else {
                            for (oj, v) in src.iter().enumerate() {
                                plane[base + oj * g.s] += v;
                            }
                        }
                    }
                }
            }
        }
    }
}

/// `z[o, j] = relu(z[o, j] + bias[o])` for columns `j0..j1` of rows `ld` apart.
pub fn bias_relu(z: &mut [f32], ld: usize, bias: &[f32], j0: usize, j1: usize) {
    for (o, b) in bias.iter().enumerate() {
        for v in &mut z[o * ld + j0..o * ld + j1] {
            *v = (*v + b).max(0.0);
        }
    }
}
