//! Stand-in for [`amx`](self) off x86-64: no AMX, so the bf16 path is never
//! chosen ([`available`] is false) and these are never called.

use crate::fused::gemm::{Mat, MatMut};

pub fn available() -> bool {
    false
}

/// # Safety
/// Never called: [`available`] is false.
pub unsafe fn gemm(_: usize, _: usize, _: usize, _: MatMut, _: bool, _: Mat, _: Mat) {
    unreachable!("no AMX off x86-64")
}

#[derive(Default)]
pub struct PackedA;

impl PackedA {
    pub fn pack(&mut self, _: &[f32], _: usize, _: usize) {
        unreachable!("no AMX off x86-64")
    }

    /// # Safety
    /// Never called: [`available`] is false.
    #[allow(clippy::too_many_arguments)]
    pub unsafe fn gemm(
        &self,
        _: usize,
        _: usize,
        _: usize,
        _: *mut f32,
        _: (isize, isize),
        _: bool,
        _: Mat,
    ) {
        unreachable!("no AMX off x86-64")
    }
}

#[derive(Default)]
pub struct PackedB;

impl PackedB {
    pub fn gather(&mut self, _: &[f32], _: &[i32], _: &[i32]) {
        unreachable!("no AMX off x86-64")
    }

    /// # Safety
    /// Never called: [`available`] is false.
    pub unsafe fn gemm(&self, _: usize, _: Mat, _: *mut f32, _: (isize, isize), _: bool) {
        unreachable!("no AMX off x86-64")
    }

    /// # Safety
    /// Never called: [`available`] is false.
    pub unsafe fn gemm_packed(&self, _: &PackedA, _: *mut f32, _: (isize, isize), _: bool) {
        unreachable!("no AMX off x86-64")
    }
}
