//! Frames written as a GIF: one global palette, and per frame only the
//! rectangle that changed, the rest transparent.

use super::palette::{Palette, TRANSPARENT};
use super::{GifStats, RecordError};
use image::RgbImage;
use std::borrow::Cow;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// A streaming GIF encoder with one global palette and frame differencing.
pub struct GifWriter {
    path: PathBuf,
    encoder: gif::Encoder<BufWriter<File>>,
    palette: Palette,
    size: (u32, u32),
    delay_cs: u16,
    prev: Option<RgbImage>,
    frames: usize,
}

impl GifWriter {
    /// Opens `path` for frames of the size of `samples[0]`; the global
    /// palette is built from `samples`, which should represent the whole
    /// recording (colours that only appear later get the nearest entry).
    pub fn create(path: &Path, samples: &[RgbImage], delay_cs: u16) -> Result<Self, RecordError> {
        let first = samples
            .first()
            .ok_or(RecordError::Empty("no palette samples"))?;
        let size = first.dimensions();
        if size.0 == 0 || size.1 == 0 || size.0 > u16::MAX as u32 || size.1 > u16::MAX as u32 {
            return Err(RecordError::TooLarge(size));
        }
        if let Some((index, s)) = samples
            .iter()
            .enumerate()
            .find(|(_, s)| s.dimensions() != size)
        {
            return Err(RecordError::FrameSize {
                index,
                expected: size,
                got: s.dimensions(),
            });
        }
        let palette = Palette::from_samples(samples);
        let file = File::create(path).map_err(|source| RecordError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let gif_err = |source| RecordError::Gif {
            path: path.to_path_buf(),
            source,
        };
        let mut encoder = gif::Encoder::new(
            BufWriter::new(file),
            size.0 as u16,
            size.1 as u16,
            &palette.table(),
        )
        .map_err(gif_err)?;
        encoder.set_repeat(gif::Repeat::Infinite).map_err(gif_err)?;
        Ok(Self {
            path: path.to_path_buf(),
            encoder,
            palette,
            size,
            delay_cs,
            prev: None,
            frames: 0,
        })
    }

    /// Appends a frame (the size given at `create`).
    pub fn push(&mut self, img: &RgbImage) -> Result<(), RecordError> {
        if img.dimensions() != self.size {
            return Err(RecordError::FrameSize {
                index: self.frames,
                expected: self.size,
                got: img.dimensions(),
            });
        }
        let (w, h) = self.size;
        // The rectangle that changed; all of it for the first frame.
        let (x0, y0, x1, y1) = match &self.prev {
            None => (0, 0, w - 1, h - 1),
            Some(prev) => {
                let mut r = (u32::MAX, u32::MAX, 0, 0);
                for (x, y, p) in img.enumerate_pixels() {
                    if prev.get_pixel(x, y) != p {
                        r = (r.0.min(x), r.1.min(y), r.2.max(x), r.3.max(y));
                    }
                }
                if r.0 == u32::MAX {
                    (0, 0, 0, 0) // nothing changed: one transparent pixel
                } else {
                    r
                }
            }
        };
        let (fw, fh) = (x1 - x0 + 1, y1 - y0 + 1);
        let mut buf = Vec::with_capacity((fw * fh) as usize);
        for y in y0..=y1 {
            for x in x0..=x1 {
                let p = img.get_pixel(x, y);
                let same = self
                    .prev
                    .as_ref()
                    .is_some_and(|prev| prev.get_pixel(x, y) == p);
                buf.push(if same {
                    TRANSPARENT
                } else {
                    self.palette.index(p.0)
                });
            }
        }
        let frame = gif::Frame {
            delay: self.delay_cs,
            dispose: gif::DisposalMethod::Keep,
            transparent: Some(TRANSPARENT),
            left: x0 as u16,
            top: y0 as u16,
            width: fw as u16,
            height: fh as u16,
            buffer: Cow::Owned(buf),
            ..gif::Frame::default()
        };
        self.encoder
            .write_frame(&frame)
            .map_err(|source| RecordError::Gif {
                path: self.path.clone(),
                source,
            })?;
        self.prev = Some(img.clone());
        self.frames += 1;
        Ok(())
    }

    /// Ends the file; says what was written.
    pub fn finish(self) -> Result<GifStats, RecordError> {
        if self.frames == 0 {
            return Err(RecordError::Empty("no frames were pushed"));
        }
        let path = self.path;
        let mut w = self
            .encoder
            .into_inner()
            .map_err(|source| RecordError::Gif {
                path: path.clone(),
                source,
            })?;
        std::io::Write::flush(&mut w).map_err(|source| RecordError::Io {
            path: path.clone(),
            source,
        })?;
        drop(w);
        let bytes = std::fs::metadata(&path)
            .map_err(|source| RecordError::Io {
                path: path.clone(),
                source,
            })?
            .len();
        Ok(GifStats {
            path,
            frames: self.frames,
            width: self.size.0,
            height: self.size.1,
            bytes,
        })
    }
}
