//! A 16-lane f32 vector as a plain array with element-wise operations. Each
//! operation is one trivially vectorisable loop, so the compiler emits
//! whole-register instructions for whatever CPU features the calling
//! function is compiled with (`#[target_feature]`): one AVX-512 register,
//! two AVX2 registers or four SSE2 registers, from the same source.

use std::ops::{Add, BitAnd, Div, Mul, Neg, Sub};

pub const LANES: usize = 16;

/// 16 f32 lanes.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub struct F(pub [f32; LANES]);

/// 16 lane masks: all bits set (true) or clear.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub struct M(pub [u32; LANES]);

macro_rules! lanewise {
    ($a:expr, $b:expr, |$x:ident, $y:ident| $e:expr) => {{
        let (a, b) = ($a, $b);
        let mut r = [Default::default(); LANES];
        for l in 0..LANES {
            let ($x, $y) = (a[l], b[l]);
            r[l] = $e;
        }
        r
    }};
}

#[inline(always)]
fn mask(c: bool) -> u32 {
    (c as u32).wrapping_neg()
}

impl F {
    #[inline(always)]
    pub fn splat(v: f32) -> F {
        F([v; LANES])
    }
    #[inline(always)]
    pub fn min(self, o: F) -> F {
        F(lanewise!(self.0, o.0, |x, y| if x < y { x } else { y }))
    }
    #[inline(always)]
    pub fn max(self, o: F) -> F {
        F(lanewise!(self.0, o.0, |x, y| if x > y { x } else { y }))
    }
    #[inline(always)]
    pub fn sqrt(self) -> F {
        F(lanewise!(self.0, self.0, |x, _y| x.sqrt()))
    }
    #[inline(always)]
    pub fn lt(self, o: F) -> M {
        M(lanewise!(self.0, o.0, |x, y| mask(x < y)))
    }
    #[inline(always)]
    pub fn gt(self, o: F) -> M {
        M(lanewise!(self.0, o.0, |x, y| mask(x > y)))
    }
    #[inline(always)]
    pub fn ge(self, o: F) -> M {
        M(lanewise!(self.0, o.0, |x, y| mask(x >= y)))
    }
    /// `self` where `m`, else `other`.
    #[inline(always)]
    pub fn select(m: M, a: F, b: F) -> F {
        let bits = lanewise!(a.0, b.0, |x, y| (x.to_bits(), y.to_bits()));
        let mut r = [0.0; LANES];
        for l in 0..LANES {
            r[l] = f32::from_bits((bits[l].0 & m.0[l]) | (bits[l].1 & !m.0[l]));
        }
        F(r)
    }
}

impl M {
    /// Per-lane select of integers.
    #[inline(always)]
    pub fn select_u32(self, a: [u32; LANES], b: [u32; LANES]) -> [u32; LANES] {
        let mut r = [0; LANES];
        for l in 0..LANES {
            r[l] = (a[l] & self.0[l]) | (b[l] & !self.0[l]);
        }
        r
    }
}

impl BitAnd for M {
    type Output = M;
    #[inline(always)]
    fn bitand(self, o: M) -> M {
        M(lanewise!(self.0, o.0, |x, y| x & y))
    }
}

macro_rules! arith {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for F {
            type Output = F;
            #[inline(always)]
            fn $f(self, o: F) -> F {
                F(lanewise!(self.0, o.0, |x, y| x $op y))
            }
        }
        impl $tr<f32> for F {
            type Output = F;
            #[inline(always)]
            fn $f(self, o: f32) -> F {
                F(lanewise!(self.0, [o; LANES], |x, y| x $op y))
            }
        }
        impl $tr<F> for f32 {
            type Output = F;
            #[inline(always)]
            fn $f(self, o: F) -> F {
                F(lanewise!([self; LANES], o.0, |x, y| x $op y))
            }
        }
    };
}
arith!(Add, add, +);
arith!(Sub, sub, -);
arith!(Mul, mul, *);
arith!(Div, div, /);

impl Neg for F {
    type Output = F;
    #[inline(always)]
    fn neg(self) -> F {
        F(lanewise!(self.0, self.0, |x, _y| -x))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanes_compute_elementwise() {
        let a = F(std::array::from_fn(|i| i as f32));
        let b = F::splat(7.5);
        assert_eq!((a + b).0[3], 10.5);
        assert_eq!((a * 2.0).0[5], 10.0);
        assert_eq!(a.min(b).0[10], 7.5);
        assert_eq!(a.max(b).0[2], 7.5);
        let m = a.lt(b);
        assert_eq!(
            F::select(m, a, b).0,
            std::array::from_fn(|i| if (i as f32) < 7.5 { i as f32 } else { 7.5 })
        );
        let ids = m.select_u32([1; LANES], [2; LANES]);
        assert_eq!(ids[0], 1);
        assert_eq!(ids[15], 2);
        assert_eq!((a.ge(b) & a.gt(F::splat(9.0))).0[10], u32::MAX);
    }
}
