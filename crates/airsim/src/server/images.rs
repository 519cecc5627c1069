//! `simGetImages` / `simGetImage`: the embedded camera's renders in AirSim's
//! response shapes.
//!
//! - `pixels_as_float`: depth images as `height*width` floats in metres.
//! - otherwise 3-channel bytes: Scene as BGR (AirSim's uncompressed byte
//!   order), Segmentation as one [`palette`](crate::palette) colour per
//!   object, depth as grey levels (metres, saturating at 255); with
//!   `compress` the same image as an RGB PNG.

use super::world::ServedWorld;
use crate::palette;
use crate::types::{image_type, ImageRequest, ImageResponse, Pose};
use serde_bytes::ByteBuf;
use skyfollow_sim::{Frame, Image, ImageType};

/// Camera names that mean the one forward camera.
pub(crate) const CAMERA_NAMES: [&str; 3] = ["0", "front_center", ""];

pub(crate) fn check_camera(method: &str, name: &str) -> Result<(), String> {
    if CAMERA_NAMES.contains(&name) {
        Ok(())
    } else {
        Err(format!(
            "{method}: no camera named {name:?}; skyfollow's drone has one forward camera, named \"0\" or \"front_center\""
        ))
    }
}

fn render_type(method: &str, r: &ImageRequest) -> Result<ImageType, String> {
    let t = ImageType::from_airsim_id(r.image_type as i64).ok_or_else(|| {
        format!(
            "{method}: image type {} is not rendered by skyfollow; use Scene (0), DepthPlanar (1), DepthPerspective (2) or Segmentation (5)",
            r.image_type
        )
    })?;
    let is_depth = matches!(t, ImageType::DepthPerspective | ImageType::DepthPlanar);
    if r.pixels_as_float && !is_depth {
        return Err(format!(
            "{method}: pixels_as_float is for depth images (1, 2); image type {} comes as bytes",
            r.image_type
        ));
    }
    Ok(t)
}

/// Answers `simGetImages(requests)` with one render of the current state.
pub(crate) fn get_images(
    w: &mut ServedWorld,
    requests: &[ImageRequest],
) -> Result<Vec<ImageResponse>, String> {
    let mut types = Vec::new();
    for r in requests {
        check_camera("simGetImages", &r.camera_name)?;
        types.push(render_type("simGetImages", r)?);
    }
    let frame = w
        .capture(&types)
        .map_err(|e| format!("simGetImages: {e}"))?;
    let stamp = w.now_ns();
    let pose = Pose::from_sim(&w.vehicle_pose());
    requests
        .iter()
        .zip(types)
        .map(|(r, t)| {
            let mut resp = response(&frame, r, t)?;
            resp.time_stamp = stamp;
            resp.camera_position = pose.position;
            resp.camera_orientation = pose.orientation;
            Ok(resp)
        })
        .collect()
}

fn depth_of(frame: &Frame, t: ImageType) -> Option<&Image<f32>> {
    match t {
        ImageType::DepthPerspective => frame.depth_perspective.as_ref(),
        ImageType::DepthPlanar => frame.depth_planar.as_ref(),
        _ => None,
    }
}

fn response(frame: &Frame, r: &ImageRequest, t: ImageType) -> Result<ImageResponse, String> {
    let missing = || format!("simGetImages: the simulator rendered no {t:?} image");
    let mut resp = ImageResponse {
        camera_name: r.camera_name.clone(),
        pixels_as_float: r.pixels_as_float,
        compress: r.compress,
        image_type: r.image_type,
        ..Default::default()
    };
    let (w, h, rgb): (usize, usize, Vec<u8>) = match t {
        ImageType::DepthPerspective | ImageType::DepthPlanar => {
            let d = depth_of(frame, t).ok_or_else(missing)?;
            if r.pixels_as_float {
                resp.width = d.width as u32;
                resp.height = d.height as u32;
                resp.image_data_float = d.data.clone();
                return Ok(resp);
            }
            let grey = d
                .data
                .iter()
                .flat_map(|&m| [m.round().clamp(0.0, 255.0) as u8; 3])
                .collect();
            (d.width, d.height, grey)
        }
        ImageType::Scene => {
            let s = frame.scene.as_ref().ok_or_else(missing)?;
            (s.width, s.height, s.data.clone())
        }
        ImageType::Segmentation => {
            let s = frame.segmentation.as_ref().ok_or_else(missing)?;
            (
                s.width,
                s.height,
                s.data.iter().flat_map(|&id| palette::color(id)).collect(),
            )
        }
    };
    resp.width = w as u32;
    resp.height = h as u32;
    resp.image_data_uint8 = ByteBuf::from(if r.compress {
        png(w, h, rgb)?
    } else if r.image_type == image_type::SCENE {
        rgb.chunks_exact(3)
            .flat_map(|p| [p[2], p[1], p[0]])
            .collect()
    } else {
        rgb
    });
    Ok(resp)
}

/// An RGB image as PNG bytes.
pub(crate) fn png(w: usize, h: usize, rgb: Vec<u8>) -> Result<Vec<u8>, String> {
    let img = image::RgbImage::from_raw(w as u32, h as u32, rgb)
        .ok_or("image buffer of the wrong size")?;
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png)
        .map_err(|e| format!("PNG encoding failed: {e}"))?;
    Ok(out.into_inner())
}
