//! `airsim-detections`: the person boxes AirSim's own detection API reports
//! (`simGetDetections` with a mesh-name filter), for AirSim worlds where the
//! segmentation colours of the person are not known.

use crate::client::AirSimClient;
use crate::config::AirSimConfig;
use crate::types::image_type;
use skyfollow_sim::{Frame, ImageType};
use skyfollow_task::{DetectError, Detection, Detector};

/// Asks the server for detections of objects named like the person. It has a
/// connection of its own, so it works beside any backend talking to the same
/// server.
pub struct AirSimDetector {
    client: AirSimClient,
    camera: String,
    addr: String,
}

impl AirSimDetector {
    /// Connects and sets the detection filter of `cfg.camera_name` (Scene
    /// image): only `cfg.person_pattern`, within `cfg.detection_radius_m`.
    pub fn connect(cfg: &AirSimConfig) -> Result<AirSimDetector, DetectError> {
        cfg.validate().map_err(DetectError::Other)?;
        let err = |e| DetectError::Other(format!("airsim-detections at {}: {e}", cfg.addr));
        let mut client = AirSimClient::connect(cfg.clone()).map_err(err)?;
        let cam = cfg.camera_name.as_str();
        let t = image_type::SCENE;
        client.sim_clear_detection_mesh_names(cam, t).map_err(err)?;
        client
            .sim_add_detection_filter_mesh_name(cam, t, &cfg.person_pattern)
            .map_err(err)?;
        client
            .sim_set_detection_filter_radius(cam, t, cfg.detection_radius_m * 100.0)
            .map_err(err)?;
        Ok(AirSimDetector {
            client,
            camera: cfg.camera_name.clone(),
            addr: cfg.addr.clone(),
        })
    }
}

impl Detector for AirSimDetector {
    fn name(&self) -> &str {
        "airsim-detections"
    }

    fn required_images(&self) -> &[ImageType] {
        // The server renders what it needs; the frame's camera gives the size.
        &[]
    }

    fn detect(&mut self, frame: &Frame) -> Result<Vec<Detection>, DetectError> {
        let cam = frame.camera.ok_or_else(|| {
            DetectError::Other(
                "airsim-detections needs the frame's camera size to normalise boxes".into(),
            )
        })?;
        let (w, h) = (cam.width as f32, cam.height as f32);
        let found = self
            .client
            .sim_get_detections(&self.camera, image_type::SCENE)
            .map_err(|e| DetectError::Other(format!("airsim-detections at {}: {e}", self.addr)))?;
        let mut out: Vec<Detection> = found
            .iter()
            .map(|d| {
                let b = d.box2d;
                let clamp = |v: f32| v.clamp(0.0, 1.0);
                Detection {
                    class: "person".into(),
                    score: 1.0,
                    bbox: [
                        clamp(b.min.x_val / w),
                        clamp(b.min.y_val / h),
                        clamp(b.max.x_val / w),
                        clamp(b.max.y_val / h),
                    ],
                }
            })
            .filter(|d| d.area() > 0.0)
            .collect();
        // Best first: the largest (nearest) box.
        out.sort_by(|a, b| b.area().total_cmp(&a.area()));
        Ok(out)
    }
}
