//! Image files to and from [`Image<u8>`], the type every backend's scene
//! image has, so file pictures and simulated frames go through the same code.

use std::path::Path;

use skyfollow_sim::Image;

/// Why an image file could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum ImageIoError {
    #[error("could not read image {path}: {message} (expected a PNG or JPEG file)")]
    Read { path: String, message: String },
    #[error("could not write image {path}: {message}")]
    Write { path: String, message: String },
}

/// Reads a PNG or JPEG file (by content, whatever its extension) as 3-channel
/// RGB: grey is expanded and alpha dropped.
pub fn load_rgb(path: &Path) -> Result<Image<u8>, ImageIoError> {
    let err = |message: String| ImageIoError::Read {
        path: path.display().to_string(),
        message,
    };
    let reader = image::ImageReader::open(path).map_err(|e| err(e.to_string()))?;
    let reader = reader
        .with_guessed_format()
        .map_err(|e| err(e.to_string()))?;
    let rgb = reader.decode().map_err(|e| err(e.to_string()))?.into_rgb8();
    Ok(Image {
        width: rgb.width() as usize,
        height: rgb.height() as usize,
        channels: 3,
        data: rgb.into_raw(),
    })
}

/// Writes a 3-channel (RGB) or 4-channel (RGBA) image as PNG.
pub fn save_png(img: &Image<u8>, path: &Path) -> Result<(), ImageIoError> {
    let err = |message: String| ImageIoError::Write {
        path: path.display().to_string(),
        message,
    };
    let color = match img.channels {
        3 => image::ExtendedColorType::Rgb8,
        4 => image::ExtendedColorType::Rgba8,
        n => {
            return Err(err(format!(
                "the image has {n} channels, expected 3 (RGB) or 4 (RGBA)"
            )))
        }
    };
    image::save_buffer_with_format(
        path,
        &img.data,
        img.width as u32,
        img.height as u32,
        color,
        image::ImageFormat::Png,
    )
    .map_err(|e| err(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_round_trip_keeps_every_value() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.png");
        let mut img = Image::<u8>::new(5, 3, 3);
        for (i, v) in img.data.iter_mut().enumerate() {
            *v = (i * 17 % 256) as u8;
        }
        save_png(&img, &path).unwrap();
        assert_eq!(load_rgb(&path).unwrap(), img);
    }

    #[test]
    fn non_images_and_bad_channel_counts_are_clear_errors() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("not.png");
        std::fs::write(&path, b"hello").unwrap();
        let err = load_rgb(&path).unwrap_err().to_string();
        assert!(
            err.contains("not.png") && err.contains("PNG or JPEG"),
            "{err}"
        );
        let err = save_png(&Image::<u8>::new(2, 2, 2), &path)
            .unwrap_err()
            .to_string();
        assert!(err.contains("2 channels"), "{err}");
    }
}
