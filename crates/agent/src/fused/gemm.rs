//! The matrix-multiply seam of the fused learner.
//!
//! Every product goes through [`gemm1`] or [`gemm2`]: `dst (+)= lhs * rhs` on strided
//! f32 matrices. Products are split in two halves by hand (rows, columns or
//! the inner dimension, whichever the shape wants) and run with
//! `rayon::join`; `gemm`'s own threading slows these skinny shapes. The split
//! is fixed by the shape alone, never by the thread count, so a result is the
//! same bit for bit on one thread or two.

/// A strided read-only matrix: element `(i, j)` at `ptr + i * rs + j * cs`.
#[derive(Clone, Copy)]
pub struct Mat {
    pub ptr: *const f32,
    pub rs: isize,
    pub cs: isize,
}

/// A strided output matrix (rows `rs` apart, columns contiguous).
#[derive(Clone, Copy)]
pub struct MatMut {
    pub ptr: *mut f32,
    pub rs: isize,
}

// SAFETY: the pointers are only dereferenced inside `run`, whose callers
// guarantee the halves handed to the two threads write disjoint elements.
unsafe impl Send for Mat {}
unsafe impl Sync for Mat {}
unsafe impl Send for MatMut {}
unsafe impl Sync for MatMut {}

impl Mat {
    /// Row-major `[rows, cols]` slice with leading dimension `ld`.
    pub fn rows(s: &[f32], ld: usize) -> Self {
        Mat {
            ptr: s.as_ptr(),
            rs: ld as isize,
            cs: 1,
        }
    }
    /// The transpose of a row-major matrix with leading dimension `ld`.
    pub fn trans(s: &[f32], ld: usize) -> Self {
        Mat {
            ptr: s.as_ptr(),
            rs: 1,
            cs: ld as isize,
        }
    }
    fn offset(self, i: usize, j: usize) -> Self {
        Mat {
            // SAFETY: within the caller's matrix (i < rows, j < cols).
            ptr: unsafe { self.ptr.offset(i as isize * self.rs + j as isize * self.cs) },
            ..self
        }
    }
}

impl MatMut {
    pub fn rows(s: &mut [f32], ld: usize) -> Self {
        MatMut {
            ptr: s.as_mut_ptr(),
            rs: ld as isize,
        }
    }
    fn offset(self, i: usize, j: usize) -> Self {
        MatMut {
            // SAFETY: within the caller's matrix.
            ptr: unsafe { self.ptr.offset(i as isize * self.rs + j as isize) },
            ..self
        }
    }
}

/// The arithmetic of the products.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Prec {
    /// f32 throughout (the `gemm` crate, AVX-512 where the CPU has it).
    #[default]
    F32,
    /// Operands rounded to bf16, f32 accumulation, on AMX tiles (every
    /// product of the network under `agent.precision = "bf16"`).
    Bf16Amx,
}

/// How a product is cut in two.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Split {
    /// One piece (small products).
    None,
    /// Rows of `dst` at the given row.
    Rows(usize),
    /// Columns of `dst` at the given column.
    Cols(usize),
}

/// Single-threaded `dst (+)= lhs * rhs` of `m x k` by `k x n`.
///
/// # Safety
/// The matrices must cover every element the strides reach and `dst` must not
/// overlap `lhs` or `rhs`.
#[allow(clippy::too_many_arguments)]
pub unsafe fn gemm1(
    prec: Prec,
    m: usize,
    n: usize,
    k: usize,
    dst: MatMut,
    acc: bool,
    lhs: Mat,
    rhs: Mat,
) {
    if m == 0 || n == 0 {
        return;
    }
    if prec == Prec::Bf16Amx && k > 0 {
        return crate::fused::amx::gemm(m, n, k, dst, acc, lhs, rhs);
    }
    if k == 0 {
        if !acc {
            for i in 0..m {
                std::slice::from_raw_parts_mut(dst.ptr.offset(i as isize * dst.rs), n).fill(0.0);
            }
        }
        return;
    }
    gemm::gemm(
        m,
        n,
        k,
        dst.ptr,
        1,
        dst.rs,
        acc,
        lhs.ptr,
        lhs.cs,
        lhs.rs,
        rhs.ptr,
        rhs.cs,
        rhs.rs,
        1.0,
        1.0,
        false,
        false,
        false,
        gemm::Parallelism::None,
    )
}

/// `dst (+)= lhs * rhs`, cut in two as `split` says, the halves on two threads.
///
/// # Safety
/// As [`gemm1`].
#[allow(clippy::too_many_arguments)]
pub unsafe fn gemm2(
    prec: Prec,
    m: usize,
    n: usize,
    k: usize,
    dst: MatMut,
    acc: bool,
    lhs: Mat,
    rhs: Mat,
    split: Split,
) {
    match split {
        Split::Rows(r) if r > 0 && r < m => {
            crate::fused::join(
                || gemm1(prec, r, n, k, dst, acc, lhs, rhs),
                || {
                    gemm1(
                        prec,
                        m - r,
                        n,
                        k,
                        dst.offset(r, 0),
                        acc,
                        lhs.offset(r, 0),
                        rhs,
                    )
                },
            );
        }
        Split::Cols(c) if c > 0 && c < n => {
            crate::fused::join(
                || gemm1(prec, m, c, k, dst, acc, lhs, rhs),
                || {
                    gemm1(
                        prec,
                        m,
                        n - c,
                        k,
                        dst.offset(0, c),
                        acc,
                        lhs,
                        rhs.offset(0, c),
                    )
                },
            );
        }
        _ => gemm1(prec, m, n, k, dst, acc, lhs, rhs),
    }
}

/// The split of `n` columns (or rows) into two halves, rounded to a multiple of 16.
pub fn half(n: usize) -> usize {
    if n < 32 {
        n / 2
    } else {
        (n / 2).div_ceil(16) * 16
    }
}

/// `dst = lhs * rhs` with the inner dimension `k` cut at `kc`: each thread
/// multiplies its half into its own buffer and the halves are added in a
/// fixed order (deterministic). `dst` is `[m, n]` contiguous; `tmp` holds `m * n`.
///
/// # Safety
/// As [`gemm1`].
#[allow(clippy::too_many_arguments)]
pub unsafe fn gemm_ksplit(
    prec: Prec,
    m: usize,
    n: usize,
    k: usize,
    kc: usize,
    dst: &mut [f32],
    tmp: &mut [f32],
    lhs: Mat,
    rhs: Mat,
) {
    let (d0, d1) = (MatMut::rows(dst, n), MatMut::rows(tmp, n));
    crate::fused::join(
        || gemm1(prec, m, n, kc, d0, false, lhs, rhs),
        || {
            gemm1(
                prec,
                m,
                n,
                k - kc,
                d1,
                false,
                lhs.offset(0, kc),
                rhs.offset(kc, 0),
            )
        },
    );
    for (a, b) in dst[..m * n].iter_mut().zip(&tmp[..m * n]) {
        *a += b;
    }
}
