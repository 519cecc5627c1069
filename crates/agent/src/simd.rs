//! Runs a hand-written loop compiled for AVX-512 where the CPU has it.
//!
//! The workspace builds for baseline x86-64 so that one binary runs on every
//! machine, and there the element-wise loops (Adam, col2im, u8-to-f32, the
//! gradient norm) auto-vectorise only four lanes wide. Called through
//! [`wide`], a loop is inlined into a copy compiled with AVX-512 enabled, and
//! that copy is chosen at run time when the CPU has it. Only the vector width
//! changes: the same IEEE operations in the same order (Rust never contracts
//! `a * b + c` into an FMA), so the results are bit-identical either way.

/// `f()`, compiled with AVX-512 when this CPU has it. `f` and what it calls
/// should be `#[inline]` so that they land in the wide copy.
#[inline(always)]
pub fn wide<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512dq,avx2")]
        unsafe fn run<R>(f: impl FnOnce() -> R) -> R {
            f()
        }
        if has_avx512() {
            // SAFETY: the CPU has every feature `run` is compiled for.
            return unsafe { run(f) };
        }
    }
    f()
}

#[cfg(target_arch = "x86_64")]
fn has_avx512() -> bool {
    use std::sync::OnceLock;
    static OK: OnceLock<bool> = OnceLock::new();
    *OK.get_or_init(|| {
        is_x86_feature_detected!("avx512f")
            && is_x86_feature_detected!("avx512bw")
            && is_x86_feature_detected!("avx512vl")
            && is_x86_feature_detected!("avx512dq")
            && is_x86_feature_detected!("avx2")
    })
}

#[cfg(test)]
mod tests {
    use super::wide;

    #[test]
    fn wide_loops_give_the_same_bits() {
        let x: Vec<f32> = (0..1003)
            .map(|i| ((i * 37 % 101) as f32 - 50.0) / 7.0)
            .collect();
        let f = |x: &[f32]| -> Vec<f32> {
            x.iter()
                .map(|v| (v * v + 1.0).sqrt() / (v.abs() + 0.5))
                .collect()
        };
        assert_eq!(wide(|| f(&x)), f(&x));
    }
}
