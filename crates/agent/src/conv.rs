//! The candle Q-network's convolution: candle's `conv2d` on an input cropped
//! to what the windows reach (see [`crop_to_windows`]). A valid (unpadded)
//! cross-correlation with a square stride, `[B, C, H, W] * [O, C, KH, KW] ->
//! [B, O, OH, OW]`, plus bias.

use candle_core::{Result, Tensor};

/// `conv(x, w) + b` with the given stride and no padding.
pub fn conv2d(x: &Tensor, w: &Tensor, b: &Tensor, stride: usize) -> Result<Tensor> {
    let y = crop_to_windows(x, w, stride)?.conv2d(w, 0, stride, 1, 1)?;
    let o = b.dims1()?;
    y.broadcast_add(&b.reshape((1, o, 1, 1))?)
}

/// `x` without the trailing rows and columns no window reaches. candle 0.11's
/// conv2d backward fails ("shape mismatch in add") when the stride does not
/// divide `input - kernel`; on the cropped input it is exact, and the crop's
/// own backward pads the unused border with zero gradient, as it should be.
pub fn crop_to_windows(x: &Tensor, w: &Tensor, stride: usize) -> Result<Tensor> {
    let (_, _, h, wd) = x.dims4()?;
    let (_, _, kh, kw) = w.dims4()?;
    if h < kh || wd < kw || stride == 0 {
        candle_core::bail!("conv2d: input {h}x{wd} smaller than kernel {kh}x{kw} or stride 0")
    }
    let used_h = (h - kh) / stride * stride + kh;
    let used_w = (wd - kw) / stride * stride + kw;
    if used_h == h && used_w == wd {
        return Ok(x.clone());
    }
    x.narrow(2, 0, used_h)?.narrow(3, 0, used_w)
}
