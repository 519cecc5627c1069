//! Raw access to candle CPU tensors, for the candle learner's Adam (`adam.rs`).

use candle_core::{CpuStorage, Layout, Result, Storage, Tensor};

/// The f32 values of contiguous CPU storage.
pub(crate) fn slice<'a>(s: &'a CpuStorage, l: &Layout) -> Result<&'a [f32]> {
    let CpuStorage::F32(v) = s else {
        candle_core::bail!("expected f32 data")
    };
    let Some((a, b)) = l.contiguous_offsets() else {
        candle_core::bail!("expected a contiguous tensor")
    };
    Ok(&v[a..b])
}

/// Runs `f` on the f32 values of a CPU tensor (copied only if not contiguous).
pub(crate) fn with_f32<R>(t: &Tensor, f: impl FnOnce(&[f32]) -> Result<R>) -> Result<R> {
    let t = t.contiguous()?;
    let (st, l) = t.storage_and_layout();
    match &*st {
        Storage::Cpu(s) => f(slice(s, l)?),
        _ => candle_core::bail!("expected a CPU tensor"),
    }
}
