//! bf16 products on Intel AMX tiles, f32 accumulation (the network's
//! products under `agent.precision = "bf16"`).
//!
//! Both operands are rounded to bf16 (round to nearest even) while they are
//! packed into tile order, multiplied with `tdpbf16ps` (a 32x32 block of the
//! result in four f32 tiles), and the result is stored or added as f32. AMX
//! intrinsics are not stable Rust, so the tile instructions are inline
//! assembly; the kernel must first grant this process the tile state
//! (`arch_prctl(ARCH_REQ_XCOMP_PERM, XFEATURE_XTILEDATA)`), which
//! [`available`] asks for once.

use crate::fused::gemm::{Mat, MatMut};
use std::arch::asm;
use std::arch::x86_64::*;
use std::cell::RefCell;
use std::sync::OnceLock;

/// Whether this CPU and kernel run AMX-BF16 (and AVX512-BF16 for the packing).
pub fn available() -> bool {
    static OK: OnceLock<bool> = OnceLock::new();
    *OK.get_or_init(|| {
        // CPUID.(7,0):EDX bit 22 AMX-BF16, bit 24 AMX-TILE.
        let l7 = __cpuid_count(7, 0);
        let amx = l7.edx & (1 << 22) != 0 && l7.edx & (1 << 24) != 0;
        if !(amx && is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("avx512bf16")) {
            return false;
        }
        const SYS_ARCH_PRCTL: i64 = 158;
        const ARCH_REQ_XCOMP_PERM: i64 = 0x1023;
        const XFEATURE_XTILEDATA: i64 = 18;
        let r: i64;
        // SAFETY: a plain syscall that only changes this process's permitted
        // extended state; rcx and r11 are clobbered by `syscall`.
        unsafe {
            asm!(
                "syscall",
                inlateout("rax") SYS_ARCH_PRCTL => r,
                in("rdi") ARCH_REQ_XCOMP_PERM,
                in("rsi") XFEATURE_XTILEDATA,
                lateout("rcx") _,
                lateout("r11") _,
                options(nostack)
            )
        };
        r == 0
    })
}

/// The palette-1 configuration: eight tiles of 16 rows x 64 bytes.
#[repr(C, align(64))]
struct TileConfig([u8; 64]);

const TILE_CONFIG: TileConfig = {
    let mut c = [0u8; 64];
    c[0] = 1;
    let mut t = 0;
    while t < 8 {
        c[16 + 2 * t] = 64;
        c[48 + t] = 16;
        t += 1;
    }
    TileConfig(c)
};

thread_local! {
    /// Packed operands, reused across calls.
    static PACK: RefCell<(Vec<u16>, Vec<u16>)> = const { RefCell::new((Vec::new(), Vec::new())) };
}

fn mask(n: usize) -> u16 {
    if n >= 16 {
        u16::MAX
    } else {
        (1u16 << n) - 1
    }
}

/// 32 values `p[0], p[s], ...` (the first `n` of them, the rest 0) as bf16.
#[target_feature(enable = "avx512f,avx512bf16,avx512bw")]
unsafe fn load32(p: *const f32, s: isize, n: usize) -> __m512i {
    if s == 1 {
        let lo = _mm512_maskz_loadu_ps(mask(n), p);
        let hi = _mm512_maskz_loadu_ps(mask(n.saturating_sub(16)), p.add(16));
        std::mem::transmute::<__m512bh, __m512i>(_mm512_cvtne2ps_pbh(hi, lo))
    } else {
        let mut v = [0f32; 32];
        for (i, x) in v.iter_mut().enumerate().take(n) {
            *x = *p.offset(i as isize * s);
        }
        let lo = _mm512_loadu_ps(v.as_ptr());
        let hi = _mm512_loadu_ps(v.as_ptr().add(16));
        std::mem::transmute::<__m512bh, __m512i>(_mm512_cvtne2ps_pbh(hi, lo))
    }
}

/// Packs `a` (`m x k`) as blocks of 32 rows x 32 depths: block `(mi, ki)` at
/// `(mi * kt + ki) * 1024`, row-major, 64 bytes a row (two 16-row tiles).
#[target_feature(enable = "avx512f,avx512bf16,avx512bw")]
unsafe fn pack_a(a: Mat, m: usize, k: usize, out: &mut [u16]) {
    let kt = k.div_ceil(32);
    let mb = m.div_ceil(32);
    for mi in 0..mb {
        for r in 0..32 {
            let i = mi * 32 + r;
            for ki in 0..kt {
                let dst = out.as_mut_ptr().add((mi * kt + ki) * 1024 + r * 32) as *mut __m512i;
                if i >= m {
                    _mm512_storeu_si512(dst, _mm512_setzero_si512());
                    continue;
                }
                let p = a.ptr.offset(i as isize * a.rs + (ki * 32) as isize * a.cs);
                _mm512_storeu_si512(dst, load32(p, a.cs, k - ki * 32));
            }
        }
    }
}

/// Packs `b` (`k x n`) in the pair-interleaved tile order of `tdpbf16ps`:
/// block `(nj, ki)` of 32 columns x 32 depths at `(nj * kt + ki) * 1024`, two
/// tiles of 16 columns, each 16 rows of (depth pair x 16 columns x 2).
#[target_feature(enable = "avx512f,avx512bf16,avx512bw")]
unsafe fn pack_b(b: Mat, k: usize, n: usize, out: &mut [u16]) {
    let kt = k.div_ceil(32);
    let nb = n.div_ceil(32);
    let o = out.as_mut_ptr();
    if b.rs == 1 {
        // Depth-contiguous (a transposed matrix): 32 depths of one column
        // convert to the 16 pairs of that column, scattered down the tile.
        let idx = _mm512_mullo_epi32(
            _mm512_set_epi32(15, 14, 13, 12, 11, 10, 9, 8, 7, 6, 5, 4, 3, 2, 1, 0),
            _mm512_set1_epi32(16),
        );
        for nj in 0..nb {
            for c in 0..32 {
                let j = nj * 32 + c;
                for ki in 0..kt {
                    let tile = o.add((nj * kt + ki) * 1024 + (c / 16) * 512 + (c % 16) * 2);
                    let v = if j < n {
                        load32(
                            b.ptr.offset(j as isize * b.cs + (ki * 32) as isize),
                            1,
                            k - ki * 32,
                        )
                    } else {
                        _mm512_setzero_si512()
                    };
                    _mm512_i32scatter_epi32::<4>(tile as *mut i32, idx, v);
                }
            }
        }
        return;
    }
    // Row pairs outermost: each pair of source rows is read once, left to right.
    for ki in 0..kt {
        for kr in 0..16 {
            let k0 = ki * 32 + 2 * kr;
            for nj in 0..nb {
                for t in 0..2 {
                    let j0 = nj * 32 + t * 16;
                    let cols = n.saturating_sub(j0).min(16);
                    let row = |kk: usize| -> __m512i {
                        if kk >= k || cols == 0 {
                            return _mm512_setzero_si512();
                        }
                        let p = b.ptr.offset(kk as isize * b.rs + j0 as isize * b.cs);
                        let v = if b.cs == 1 {
                            _mm512_maskz_loadu_ps(mask(cols), p)
                        } else {
                            let mut v = [0f32; 16];
                            for (i, x) in v.iter_mut().enumerate().take(cols) {
                                *x = *p.offset(i as isize * b.cs);
                            }
                            _mm512_loadu_ps(v.as_ptr())
                        };
                        let h = std::mem::transmute::<__m256bh, __m256i>(_mm512_cvtneps_pbh(v));
                        _mm512_cvtepu16_epi32(h)
                    };
                    let v = _mm512_or_si512(row(k0), _mm512_slli_epi32::<16>(row(k0 + 1)));
                    let dst = o.add((nj * kt + ki) * 1024 + t * 512 + kr * 32) as *mut __m512i;
                    _mm512_storeu_si512(dst, v);
                }
            }
        }
    }
}

/// `dst (+)= a * b` for `m x k` by `k x n` in bf16 with f32 accumulation.
///
/// # Safety
/// [`available`] must be true; the matrices cover every element the strides
/// reach and `dst` overlaps neither operand.
pub unsafe fn gemm(m: usize, n: usize, k: usize, dst: MatMut, acc: bool, a: Mat, b: Mat) {
    // Packing a depth-contiguous right operand scatters (slow); when that is
    // the larger operand, compute the transpose `dst^T = b^T a^T` instead.
    let scatter = |l: Mat, r: Mat, m: usize, n: usize| {
        (if r.rs == 1 && r.cs != 1 { k * n } else { 0 }) + (if l.cs != 1 { m * k } else { 0 })
    };
    let (bt, at) = (
        Mat {
            ptr: b.ptr,
            rs: b.cs,
            cs: b.rs,
        },
        Mat {
            ptr: a.ptr,
            rs: a.cs,
            cs: a.rs,
        },
    );
    if scatter(bt, at, n, m) < scatter(a, b, m, n) {
        run(n, m, k, dst.ptr, (1, dst.rs), acc, bt, at)
    } else {
        run(m, n, k, dst.ptr, (dst.rs, 1), acc, a, b)
    }
}

/// A row-major `m x k` matrix packed once as a left operand, for reuse (the
/// hidden layers' weights, used by several products per update).
#[derive(Default)]
pub struct PackedA {
    data: Vec<u16>,
    m: usize,
    k: usize,
}

impl PackedA {
    /// Packs `w` (`m x k`, row-major). Needs [`available`].
    pub fn pack(&mut self, w: &[f32], m: usize, k: usize) {
        assert!(available() && w.len() >= m * k);
        let n = m.div_ceil(32) * k.div_ceil(32) * 1024;
        if self.data.len() < n {
            self.data.resize(n, 0);
        }
        // Two halves of whole 32-row blocks, one per thread (a large matrix:
        // the hidden layers' weights; a convolution's kernel packs on one).
        let kt = k.div_ceil(32);
        let mh = if m * k >= 1 << 20 {
            m.div_ceil(32) / 2 * 32
        } else {
            0
        };
        let (d0, d1) = self.data.split_at_mut(mh / 32 * kt * 1024);
        let (a0, a1) = (Mat::rows(w, k), Mat::rows(&w[mh * k..], k));
        // SAFETY: AVX512-BF16 is present (checked by `available`); the halves
        // read disjoint rows and write disjoint blocks.
        crate::fused::join(
            || unsafe { pack_a(a0, mh, k, d0) },
            || unsafe { pack_a(a1, m - mh, k, d1) },
        );
        (self.m, self.k) = (m, k);
    }

    /// `dst (+)= self[r0..r0 + rows] * b` (`b` is `k x n`); `r0` a multiple of 32.
    ///
    /// # Safety
    /// As [`gemm()`]; `dst` element `(i, j)` at `dst + i * ds.0 + j * ds.1`.
    #[allow(clippy::too_many_arguments)]
    pub unsafe fn gemm(
        &self,
        r0: usize,
        rows: usize,
        n: usize,
        dst: *mut f32,
        ds: (isize, isize),
        acc: bool,
        b: Mat,
    ) {
        assert!(r0.is_multiple_of(32) && r0 + rows <= self.m);
        let kt = self.k.div_ceil(32);
        let nb = n.div_ceil(32);
        let a = &self.data[r0 / 32 * kt * 1024..];
        PACK.with(|p| {
            let mut p = p.borrow_mut();
            let pb = &mut p.1;
            if pb.len() < nb * kt * 1024 {
                pb.resize(nb * kt * 1024, 0);
            }
            pack_b(b, self.k, n, pb);
            kernel(rows, n, kt, dst, ds, acc, a, pb);
        })
    }
}

/// A right operand gathered straight from a convolution's input into tile
/// order: `G[p, j] = x[depth[p] + col[j]]`, `p < depth.len()` the depth. With
/// im2col's row and column offsets (see [`crate::fused::conv::ColIndex`]) it
/// is the column matrix (depth = kernel taps, the forward) or its transpose
/// (depth = output positions, the weight gradient), without writing the f32
/// columns first: one pass over the input instead of three over the columns.
#[derive(Default)]
pub struct PackedB {
    data: Vec<u16>,
    k: usize,
    n: usize,
}

impl PackedB {
    /// Gathers and packs `G` in tile order. Needs [`available`].
    ///
    /// # Panics
    /// If an offset pair reaches outside `x`.
    pub fn gather(&mut self, x: &[f32], depth: &[i32], col: &[i32]) {
        assert!(available());
        let reach = |o: &[i32]| o.iter().copied().max().unwrap_or(0);
        let least = |o: &[i32]| o.iter().copied().min().unwrap_or(0);
        assert!(
            least(depth) >= 0 && least(col) >= 0 && (reach(depth) + reach(col)) < x.len() as i32,
            "gather outside its input"
        );
        let (k, n) = (depth.len(), col.len());
        let len = k.div_ceil(32) * n.div_ceil(32) * 1024;
        if self.data.len() < len {
            self.data.resize(len, 0);
        }
        // SAFETY: AVX512-BF16 is present; every offset pair is inside `x` (checked).
        unsafe { pack_b_gather(x.as_ptr(), depth, col, &mut self.data) };
        (self.k, self.n) = (k, n);
    }

    /// `dst (+)= a * G` for a prepacked `a` (its depth `k` as gathered).
    ///
    /// # Safety
    /// As [`gemm()`]; `dst` element `(i, j)` at `dst + i * ds.0 + j * ds.1`.
    pub unsafe fn gemm_packed(&self, a: &PackedA, dst: *mut f32, ds: (isize, isize), acc: bool) {
        assert_eq!(a.k, self.k, "depths of the packed operands");
        kernel(
            a.m,
            self.n,
            self.k.div_ceil(32),
            dst,
            ds,
            acc,
            &a.data,
            &self.data,
        );
    }

    /// `dst (+)= a * G` for `a` of `m x k` (`k` as gathered).
    ///
    /// # Safety
    /// As [`gemm()`]; `dst` element `(i, j)` at `dst + i * ds.0 + j * ds.1`.
    pub unsafe fn gemm(&self, m: usize, a: Mat, dst: *mut f32, ds: (isize, isize), acc: bool) {
        let kt = self.k.div_ceil(32);
        PACK.with(|p| {
            let mut p = p.borrow_mut();
            let pa = &mut p.0;
            if pa.len() < m.div_ceil(32) * kt * 1024 {
                pa.resize(m.div_ceil(32) * kt * 1024, 0);
            }
            pack_a(a, m, self.k, pa);
            kernel(m, self.n, kt, dst, ds, acc, pa, &self.data);
        })
    }
}

/// Packs `G[p, j] = x[depth[p] + col[j]]` in [`pack_b`]'s tile order: each
/// tile row is 16 columns of one depth pair, two masked 16-lane gathers.
#[target_feature(enable = "avx512f,avx512bf16,avx512bw")]
unsafe fn pack_b_gather(x: *const f32, depth: &[i32], col: &[i32], out: &mut [u16]) {
    let (k, n) = (depth.len(), col.len());
    let kt = k.div_ceil(32);
    let o = out.as_mut_ptr();
    let zero = _mm512_setzero_ps();
    let row = |p: usize, idx: __m512i, m: u16| -> __m512i {
        if p >= k || m == 0 {
            return _mm512_setzero_si512();
        }
        let v = _mm512_mask_i32gather_ps::<4>(zero, m, idx, x.offset(depth[p] as isize));
        _mm512_cvtepu16_epi32(std::mem::transmute::<__m256bh, __m256i>(
            _mm512_cvtneps_pbh(v),
        ))
    };
    for jc in 0..n.div_ceil(16) {
        let (nj, t) = (jc / 2, jc % 2);
        let m = mask(n - jc * 16);
        let idx = _mm512_maskz_loadu_epi32(m, col.as_ptr().add(jc * 16));
        for ki in 0..kt {
            let tile = o.add((nj * kt + ki) * 1024 + t * 512);
            for kr in 0..16 {
                let p = ki * 32 + 2 * kr;
                let v =
                    _mm512_or_si512(row(p, idx, m), _mm512_slli_epi32::<16>(row(p + 1, idx, m)));
                _mm512_storeu_si512(tile.add(kr * 32) as *mut __m512i, v);
            }
        }
    }
    // An odd last 16-column tile of a 32-column block is all padding.
    if n.div_ceil(16) % 2 == 1 {
        let nj = n.div_ceil(32) - 1;
        for ki in 0..kt {
            std::ptr::write_bytes(o.add((nj * kt + ki) * 1024 + 512), 0, 512);
        }
    }
}

#[allow(clippy::too_many_arguments)]
unsafe fn run(
    m: usize,
    n: usize,
    k: usize,
    dst: *mut f32,
    ds: (isize, isize),
    acc: bool,
    a: Mat,
    b: Mat,
) {
    let kt = k.div_ceil(32);
    let (mb, nb) = (m.div_ceil(32), n.div_ceil(32));
    PACK.with(|p| {
        let mut p = p.borrow_mut();
        let (pa, pb) = &mut *p;
        if pa.len() < mb * kt * 1024 {
            pa.resize(mb * kt * 1024, 0);
        }
        if pb.len() < nb * kt * 1024 {
            pb.resize(nb * kt * 1024, 0);
        }
        pack_a(a, m, k, pa);
        pack_b(b, k, n, pb);
        kernel(m, n, kt, dst, ds, acc, pa, pb);
    })
}

/// Moves the four f32 accumulator tiles `tmm0..tmm3` (a 32x32 block: tile
/// `t` at column `16 * (t % 2)`, row `16 * (t / 2)`, rows `row` floats
/// apart) between memory at `base` and the tiles, one instruction per tile.
macro_rules! acc_tiles {
    ($base:expr, $row:expr, $t0:literal, $t1:literal, $t2:literal, $t3:literal) => {{
        let (base, row) = ($base, $row);
        asm!(
            $t0, $t1, $t2, $t3,
            d0 = in(reg) base,
            d1 = in(reg) base.add(16),
            d2 = in(reg) base.offset(16 * row),
            d3 = in(reg) base.offset(16 * row + 16),
            s = in(reg) row as usize * 4,
            options(nostack)
        )
    }};
}

/// The four accumulator tiles from memory at `base` (layout of
/// `acc_tiles!`).
#[inline(always)]
unsafe fn load_acc(base: *const f32, row: isize) {
    acc_tiles!(
        base,
        row,
        "tileloadd tmm0, [{d0} + {s}*1]",
        "tileloadd tmm1, [{d1} + {s}*1]",
        "tileloadd tmm2, [{d2} + {s}*1]",
        "tileloadd tmm3, [{d3} + {s}*1]"
    )
}

/// The four accumulator tiles to memory at `base` (layout of
/// `acc_tiles!`).
#[inline(always)]
unsafe fn store_acc(base: *mut f32, row: isize) {
    acc_tiles!(
        base,
        row,
        "tilestored [{d0} + {s}*1], tmm0",
        "tilestored [{d1} + {s}*1], tmm1",
        "tilestored [{d2} + {s}*1], tmm2",
        "tilestored [{d3} + {s}*1], tmm3"
    )
}

/// k-steps (2 kB blocks) to prefetch ahead in [`kernel`].
const PREFETCH: usize = 4;

#[allow(clippy::too_many_arguments)]
#[target_feature(enable = "avx512f")]
unsafe fn kernel(
    m: usize,
    n: usize,
    kt: usize,
    dst: *mut f32,
    (rs, cs): (isize, isize),
    acc: bool,
    pa: &[u16],
    pb: &[u16],
) {
    let (mb, nb) = (m.div_ceil(32), n.div_ceil(32));
    #[repr(C, align(64))]
    struct Block([f32; 1024]);
    let mut c = Block([0.0; 1024]);
    asm!("ldtilecfg [{0}]", in(reg) TILE_CONFIG.0.as_ptr(), options(nostack));
    for mi in 0..mb {
        for nj in 0..nb {
            // A whole 32x32 block of a row-major destination: the tiles load
            // (to accumulate) and store straight from and to it.
            let full = cs == 1 && m - mi * 32 >= 32 && n - nj * 32 >= 32;
            let d0 = dst.offset((mi * 32) as isize * rs + (nj * 32) as isize * cs);
            if full && acc {
                load_acc(d0, rs);
            } else {
                asm!(
                    "tilezero tmm0",
                    "tilezero tmm1",
                    "tilezero tmm2",
                    "tilezero tmm3",
                    options(nostack)
                );
            }
            for ki in 0..kt {
                let ap = pa.as_ptr().add((mi * kt + ki) * 1024);
                let bp = pb.as_ptr().add((nj * kt + ki) * 1024);
                // The left operand of a narrow product (one column block: the
                // hidden layers' weights) streams from memory; fetch it ahead.
                if nb == 1 {
                    let ahead = ap.wrapping_add(PREFETCH * 1024) as *const i8;
                    for line in 0..32 {
                        _mm_prefetch::<_MM_HINT_T0>(ahead.wrapping_add(line * 64));
                    }
                }
                asm!(
                    "tileloadd tmm4, [{a} + {s}*1]",
                    "tileloadd tmm5, [{a2} + {s}*1]",
                    "tileloadd tmm6, [{b} + {s}*1]",
                    "tileloadd tmm7, [{b2} + {s}*1]",
                    "tdpbf16ps tmm0, tmm4, tmm6",
                    "tdpbf16ps tmm1, tmm4, tmm7",
                    "tdpbf16ps tmm2, tmm5, tmm6",
                    "tdpbf16ps tmm3, tmm5, tmm7",
                    a = in(reg) ap,
                    a2 = in(reg) ap.add(512),
                    b = in(reg) bp,
                    b2 = in(reg) bp.add(512),
                    s = in(reg) 64usize,
                    options(nostack)
                );
            }
            if full {
                store_acc(d0, rs);
                continue;
            }
            let cp = c.0.as_mut_ptr();
            store_acc(cp, 32);
            let rows = (m - mi * 32).min(32);
            let cols = n - nj * 32;
            let cols = cols.min(32);
            if cs != 1 {
                for r in 0..rows {
                    for j in 0..cols {
                        let d =
                            dst.offset((mi * 32 + r) as isize * rs + (nj * 32 + j) as isize * cs);
                        let v = *cp.add(r * 32 + j);
                        *d = if acc { *d + v } else { v };
                    }
                }
                continue;
            }
            for r in 0..rows {
                let d = dst.offset((mi * 32 + r) as isize * rs + (nj * 32) as isize);
                for t in 0..2 {
                    let w = cols.saturating_sub(t * 16).min(16);
                    if w == 0 {
                        break;
                    }
                    let mk = mask(w);
                    let v = _mm512_loadu_ps(cp.add(r * 32 + t * 16));
                    let dp = d.add(t * 16);
                    let v = if acc {
                        _mm512_add_ps(_mm512_maskz_loadu_ps(mk, dp), v)
                    } else {
                        v
                    };
                    _mm512_mask_storeu_ps(dp, mk, v);
                }
            }
        }
    }
    asm!("tilerelease", options(nostack));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gathered_operand_matches_the_dense_one() {
        if !crate::tests::fused::amx_here() {
            return;
        }
        // x holds small integers (exact in bf16); G[p, j] = x[depth[p] + col[j]].
        let x: Vec<f32> = (0..400).map(|i| ((i * 7 % 23) as f32) - 11.0).collect();
        let (m, k, n) = (35, 37, 41);
        let depth: Vec<i32> = (0..k as i32).map(|p| (p * 5) % 97).collect();
        let col: Vec<i32> = (0..n as i32).map(|j| (j * 3) % 101 + 100).collect();
        let a: Vec<f32> = (0..m * k).map(|i| ((i * 5 % 9) as f32) - 4.0).collect();
        let g: Vec<f32> = (0..k * n)
            .map(|i| x[(depth[i / n] + col[i % n]) as usize])
            .collect();
        let mut want = vec![0.0f32; m * n];
        unsafe {
            gemm(
                m,
                n,
                k,
                MatMut::rows(&mut want, n),
                false,
                Mat::rows(&a, k),
                Mat::rows(&g, n),
            )
        };
        let mut pb = PackedB::default();
        pb.gather(&x, &depth, &col);
        let mut got = vec![1.0f32; m * n];
        unsafe {
            pb.gemm(
                m,
                Mat::rows(&a, k),
                got.as_mut_ptr(),
                (n as isize, 1),
                false,
            )
        };
        assert_eq!(got, want);
        // Transposed destination and accumulation.
        let mut t = vec![0.0f32; n * m];
        unsafe { pb.gemm(m, Mat::rows(&a, k), t.as_mut_ptr(), (1, m as isize), false) };
        unsafe { pb.gemm(m, Mat::rows(&a, k), t.as_mut_ptr(), (1, m as isize), true) };
        for i in 0..m {
            for j in 0..n {
                assert_eq!(t[j * m + i], 2.0 * want[i * n + j]);
            }
        }
    }

    #[test]
    fn amx_matches_f32_on_every_layout() {
        if !crate::tests::fused::amx_here() {
            return;
        }
        let (m, n, k) = (37, 45, 70);
        let a: Vec<f32> = (0..m * k)
            .map(|i| ((i * 7 % 13) as f32 - 6.0) / 8.0)
            .collect();
        let b: Vec<f32> = (0..k * n)
            .map(|i| ((i * 5 % 11) as f32 - 5.0) / 4.0)
            .collect();
        let want: Vec<f32> = (0..m * n)
            .map(|x| (0..k).map(|p| a[x / n * k + p] * b[p * n + x % n]).sum())
            .collect();
        // Values are exact in bf16, so the products agree to f32 rounding.
        let at: Vec<f32> = (0..k * m).map(|x| a[x % m * k + x / m]).collect();
        let bt: Vec<f32> = (0..n * k).map(|x| b[x % k * n + x / k]).collect();
        for (la, lb) in [
            (Mat::rows(&a, k), Mat::rows(&b, n)),
            (Mat::trans(&at, m), Mat::trans(&bt, k)),
            (Mat::rows(&a, k), Mat::trans(&bt, k)),
            (Mat::trans(&at, m), Mat::rows(&b, n)),
        ] {
            let mut d = vec![1.0f32; m * n];
            unsafe { gemm(m, n, k, MatMut::rows(&mut d, n), false, la, lb) };
            for (x, y) in d.iter().zip(&want) {
                assert!((x - y).abs() < 1e-3, "{x} vs {y}");
            }
            unsafe { gemm(m, n, k, MatMut::rows(&mut d, n), true, la, lb) };
            for (x, y) in d.iter().zip(&want) {
                assert!((x - 2.0 * y).abs() < 2e-3, "acc {x} vs {y}");
            }
        }
    }
}
