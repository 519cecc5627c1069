//! [`AirSimSim`]: the [`Simulator`] backend for an AirSim server (a real one,
//! or `skyfollow serve`).
//!
//! Stepping is lock-step by default: the world stays paused, and
//! `apply(command, dt)` sends `moveByVelocityBodyFrame` for `dt` and then
//! `simContinueForTime(dt)`, so training runs as fast as the server renders
//! and does not depend on network latency.
//!
//! Against `skyfollow serve` (detected with the `skyfollowVersion`
//! extension) episodes are exact: `reset(seed)` uses `skyfollowReset(seed)`
//! and the frames equal the in-process backend's for the same seed. Against a
//! real AirSim, `reset` ignores the seed (the Unreal level decides the
//! start), and the collision flag, which AirSim only clears on `reset`, is
//! compared by time stamp.

use crate::client::AirSimClient;
use crate::config::AirSimConfig;
use crate::palette;
use crate::rpc::RpcError;
use crate::types::{drivetrain, image_type, ImageRequest, ImageResponse, YawMode};
use glam::Vec3;
use skyfollow_sim::{
    CameraSpec, CollisionState, Frame, Image, ImageType, Pose, SimError, SimResult, Simulator,
    VehicleState, VelocityCommand,
};
use std::time::{Duration, Instant};

/// A wildcard (`*`, `?`) as an anchored regular expression, for
/// `simListSceneObjects`.
pub fn wildcard_regex(pattern: &str) -> String {
    let mut re = String::new();
    for c in pattern.chars() {
        match c {
            '*' => re.push_str(".*"),
            '?' => re.push('.'),
            c => re.push_str(&regex::escape(&c.to_string())),
        }
    }
    re
}

fn backend(addr: &str) -> impl Fn(RpcError) -> SimError + '_ {
    move |e| SimError::Backend(format!("AirSim at {addr}: {e}"))
}

/// The AirSim backend.
pub struct AirSimSim {
    client: AirSimClient,
    cfg: AirSimConfig,
    /// The server is `skyfollow serve` (exact, seeded episodes).
    skyfollow: bool,
    camera: CameraSpec,
    person: Option<String>,
    person_id: Option<u8>,
    /// World position of the vehicle frame's origin.
    origin: Vec3,
    /// Time stamp (ns) of the episode's start.
    start_ns: u64,
    /// Time stamp of a collision that was already there at the episode's
    /// start (AirSim keeps the flag until reset), 0 if none.
    stale_collision_ns: u64,
    collision: CollisionState,
}

impl AirSimSim {
    /// Connects, takes API control, pauses (lock-step) and learns the camera
    /// and the person's name. Use with `--backend airsim --airsim-addr A`:
    /// `AirSimSim::connect(&AirSimConfig::at(A))`.
    pub fn connect(cfg: &AirSimConfig) -> SimResult<AirSimSim> {
        cfg.validate().map_err(SimError::Backend)?;
        let err = backend(&cfg.addr);
        let mut client = AirSimClient::connect(cfg.clone()).map_err(&err)?;
        client.confirm_connection().map_err(&err)?;
        let skyfollow = match client.skyfollow_version() {
            Ok(_) => true,
            Err(RpcError::Remote { .. }) => false,
            Err(e) => return Err(err(e)),
        };
        if cfg.lock_step {
            client.sim_pause(true).map_err(&err)?;
        }
        let mut sim = AirSimSim {
            client,
            cfg: cfg.clone(),
            skyfollow,
            camera: CameraSpec {
                width: 0,
                height: 0,
                fov_h: 90f32.to_radians(),
            },
            person: None,
            person_id: None,
            origin: Vec3::ZERO,
            start_ns: 0,
            stale_collision_ns: 0,
            collision: CollisionState::default(),
        };
        sim.take_control()?;
        sim.learn_camera()?;
        Ok(sim)
    }

    /// The client, for calls the trait does not cover.
    pub fn client(&mut self) -> &mut AirSimClient {
        &mut self.client
    }

    /// Whether the server is `skyfollow serve`.
    pub fn is_skyfollow_server(&self) -> bool {
        self.skyfollow
    }

    /// The scene object followed as the person, if any matched.
    pub fn person_name(&self) -> Option<&str> {
        self.person.as_deref()
    }

    fn err(&self) -> impl Fn(RpcError) -> SimError + '_ {
        backend(&self.cfg.addr)
    }

    fn take_control(&mut self) -> SimResult<()> {
        let addr = self.cfg.addr.clone();
        let err = backend(&addr);
        self.client.enable_api_control(true).map_err(&err)?;
        self.client.arm_disarm(true).map_err(&err)?;
        Ok(())
    }

    fn learn_camera(&mut self) -> SimResult<()> {
        let camera = self.cfg.camera_name.clone();
        let fov = match self.client.sim_get_camera_info(&camera) {
            Ok(info) if info.fov.is_finite() && info.fov > 0.0 => info.fov,
            _ => 90.0,
        };
        let req = ImageRequest {
            camera_name: camera.clone(),
            image_type: image_type::DEPTH_PERSPECTIVE,
            pixels_as_float: true,
            compress: false,
        };
        let r = self.client.sim_get_images(&[req]).map_err(self.err())?;
        let r = r.first().ok_or_else(|| {
            SimError::Backend(format!(
                "AirSim at {}: simGetImages answered no image for camera {camera:?}",
                self.cfg.addr
            ))
        })?;
        if r.width == 0 || r.height == 0 {
            return Err(SimError::Backend(format!(
                "AirSim at {}: camera {camera:?} gave an empty image ({}); check the camera name",
                self.cfg.addr, r.message
            )));
        }
        let most = skyfollow_sim::config::MAX_IMAGE_SIDE;
        if r.width as usize > most || r.height as usize > most {
            return Err(SimError::Backend(format!(
                "AirSim at {}: camera {camera:?} is {}x{}: expected at most {most} pixels a side",
                self.cfg.addr, r.width, r.height
            )));
        }
        self.camera = CameraSpec {
            width: r.width as usize,
            height: r.height as usize,
            fov_h: fov.to_radians(),
        };
        Ok(())
    }

    /// Finds the person and the vehicle's origin, and notes the episode's
    /// start time and any stale collision.
    fn start_episode(&mut self) -> SimResult<()> {
        let re = wildcard_regex(&self.cfg.person_pattern);
        let mut names = self
            .client
            .sim_list_scene_objects(&re)
            .map_err(self.err())?;
        names.sort();
        self.person = names.into_iter().next();
        self.person_id = match &self.person {
            Some(name) => match self
                .client
                .call_as::<i64>("simGetSegmentationObjectID", vec![name.as_str().into()])
            {
                Ok(id) if (1..=255).contains(&id) => Some(id as u8),
                _ => None,
            },
            None => None,
        };
        let object = self.cfg.vehicle_object.clone();
        let world = self
            .client
            .sim_get_object_pose(&object)
            .map_err(self.err())?;
        let local = self.client.sim_get_vehicle_pose().map_err(self.err())?;
        self.origin = if world.position.is_finite() && local.position.is_finite() {
            world.position.to_glam() - local.position.to_glam()
        } else {
            Vec3::ZERO
        };
        let state = self.client.get_multirotor_state().map_err(self.err())?;
        self.start_ns = state.timestamp;
        let c = self.client.sim_get_collision_info().map_err(self.err())?;
        self.stale_collision_ns = if c.has_collided { c.time_stamp } else { 0 };
        self.collision = CollisionState::default();
        Ok(())
    }

    /// Waits until the server has paused again after `simContinueForTime`
    /// (a real AirSim answers at once and pauses later).
    fn wait_paused(&mut self) -> SimResult<()> {
        let deadline = Instant::now() + Duration::from_secs_f64(self.cfg.call_timeout_s);
        while !self.client.sim_is_paused().map_err(self.err())? {
            if Instant::now() > deadline {
                return Err(SimError::Backend(format!(
                    "AirSim at {}: the simulation did not pause again within {} s after simContinueForTime",
                    self.cfg.addr, self.cfg.call_timeout_s
                )));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        Ok(())
    }

    fn request(&self, t: ImageType) -> ImageRequest {
        let depth = matches!(t, ImageType::DepthPerspective | ImageType::DepthPlanar);
        ImageRequest {
            camera_name: self.cfg.camera_name.clone(),
            image_type: t.airsim_id() as i32,
            pixels_as_float: depth,
            compress: false,
        }
    }

    fn update_collision(&mut self) -> SimResult<()> {
        if self.collision.has_collided {
            return Ok(());
        }
        let c = self.client.sim_get_collision_info().map_err(self.err())?;
        if c.has_collided && c.time_stamp != self.stale_collision_ns {
            self.collision = CollisionState {
                has_collided: true,
                time: c.time_stamp.saturating_sub(self.start_ns) as f64 / 1e9,
                object_id: u8::try_from(c.object_id).unwrap_or(0),
            };
        }
        Ok(())
    }
}

/// An image response as a skyfollow image, checking its size against the
/// camera learned at connect (a server's sizes are not trusted: a wrong one
/// would otherwise reach the observation encoder). Public for the client
/// fuzz target.
pub fn decode_image(
    r: &ImageResponse,
    t: ImageType,
    camera: &CameraSpec,
    frame: &mut Frame,
) -> Result<(), String> {
    let (w, h) = (r.width as usize, r.height as usize);
    let what = format!("{t:?} image of {w}x{h}");
    if (w, h) != (camera.width, camera.height) {
        return Err(format!(
            "{what}: expected the camera's {}x{}",
            camera.width, camera.height
        ));
    }
    match t {
        ImageType::DepthPerspective | ImageType::DepthPlanar => {
            if r.image_data_float.len() != w * h {
                return Err(format!(
                    "{what}: expected {} floats, got {}",
                    w * h,
                    r.image_data_float.len()
                ));
            }
            let img = Image {
                width: w,
                height: h,
                channels: 1,
                data: r.image_data_float.clone(),
            };
            if t == ImageType::DepthPerspective {
                frame.depth_perspective = Some(img);
            } else {
                frame.depth_planar = Some(img);
            }
        }
        ImageType::Scene | ImageType::Segmentation => {
            let bytes = &r.image_data_uint8;
            if r.compress || bytes.len() != w * h * 3 {
                return Err(format!(
                    "{what}: expected {} uncompressed bytes, got {}",
                    w * h * 3,
                    bytes.len()
                ));
            }
            if t == ImageType::Scene {
                // AirSim sends BGR.
                let data = bytes
                    .chunks_exact(3)
                    .flat_map(|p| [p[2], p[1], p[0]])
                    .collect();
                frame.scene = Some(Image {
                    width: w,
                    height: h,
                    channels: 3,
                    data,
                });
            } else {
                let data = bytes
                    .chunks_exact(3)
                    .map(|p| palette::id_of([p[0], p[1], p[2]]))
                    .collect();
                frame.segmentation = Some(Image {
                    width: w,
                    height: h,
                    channels: 1,
                    data,
                });
            }
        }
    }
    Ok(())
}

impl Simulator for AirSimSim {
    fn reset(&mut self, seed: u64) -> SimResult<()> {
        if self.skyfollow {
            self.client.skyfollow_reset(seed).map_err(self.err())?;
        } else {
            self.client.reset().map_err(self.err())?;
        }
        if self.cfg.lock_step {
            self.client.sim_pause(true).map_err(self.err())?;
        }
        self.take_control()?;
        self.start_episode()
    }

    fn takeoff(&mut self) -> SimResult<()> {
        // skyfollow serve climbs at once even when paused; a real AirSim
        // only moves while running.
        let unpause = self.cfg.lock_step && !self.skyfollow;
        if unpause {
            self.client.sim_pause(false).map_err(self.err())?;
        }
        let ok = self.client.takeoff(20.0).map_err(self.err());
        if unpause {
            self.client.sim_pause(true).map_err(self.err())?;
        }
        ok?;
        // A takeoff from the ground may touch it: that is not a crash.
        let c = self.client.sim_get_collision_info().map_err(self.err())?;
        if c.has_collided && !self.skyfollow {
            self.stale_collision_ns = c.time_stamp;
        }
        Ok(())
    }

    fn apply(&mut self, command: VelocityCommand, duration: f32) -> SimResult<()> {
        if !(duration.is_finite() && duration >= 0.0) {
            return Err(SimError::Backend(format!(
                "apply: duration must be >= 0 seconds, got {duration}"
            )));
        }
        let yaw = YawMode {
            is_rate: true,
            yaw_or_rate: (command.yaw_rate as f64).to_degrees(),
        };
        let params = self.client.velocity_params(
            [command.forward as f64, 0.0, command.vertical as f64],
            duration as f64,
            drivetrain::MAX_DEGREE_OF_FREEDOM,
            yaw,
        );
        if !self.cfg.lock_step {
            self.client
                .call("moveByVelocityBodyFrame", params)
                .map_err(self.err())?;
            return Ok(());
        }
        let pending = self
            .client
            .send("moveByVelocityBodyFrame", params)
            .map_err(self.err())?;
        self.client
            .sim_continue_for_time(duration as f64)
            .map_err(self.err())?;
        if self.skyfollow {
            // Answered once the motion has ended, i.e. now: errors surface.
            self.client.wait(pending).map_err(self.err())?;
        } else {
            // A real AirSim may answer the move only when it next runs.
            self.client.forget(pending);
            self.wait_paused()?;
        }
        Ok(())
    }

    fn capture(&mut self, requests: &[ImageType]) -> SimResult<Frame> {
        let mut types: Vec<ImageType> = Vec::new();
        for t in requests {
            if !types.contains(t) {
                types.push(*t);
            }
        }
        let mut frame = Frame {
            camera: Some(self.camera),
            person_id: self.person_id,
            ..Frame::default()
        };
        if !types.is_empty() {
            let reqs: Vec<ImageRequest> = types.iter().map(|t| self.request(*t)).collect();
            let responses = self.client.sim_get_images(&reqs).map_err(self.err())?;
            if responses.len() != reqs.len() {
                return Err(SimError::Backend(format!(
                    "AirSim at {}: asked for {} images, got {}",
                    self.cfg.addr,
                    reqs.len(),
                    responses.len()
                )));
            }
            for (r, t) in responses.iter().zip(&types) {
                decode_image(r, *t, &self.camera, &mut frame)
                    .map_err(|e| SimError::Backend(format!("AirSim at {}: {e}", self.cfg.addr)))?;
            }
        }
        let state = self.client.get_multirotor_state().map_err(self.err())?;
        let k = state.kinematics_estimated;
        let (pitch, roll, yaw) = k.orientation.to_euler();
        frame.time = state.timestamp.saturating_sub(self.start_ns) as f64 / 1e9;
        frame.vehicle = VehicleState {
            pose: Pose {
                position: k.position.to_glam() + self.origin,
                yaw,
                pitch,
                roll,
            },
            velocity: k.linear_velocity.to_glam(),
            yaw_rate: k.angular_velocity.z_val,
        };
        self.update_collision()?;
        frame.collision = self.collision;
        if let Some(name) = self.person.clone() {
            let p = self.client.sim_get_object_pose(&name).map_err(self.err())?;
            if p.position.is_finite() {
                frame.person = Some(p.to_sim());
            }
        }
        Ok(frame)
    }

    fn camera(&self) -> CameraSpec {
        self.camera
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wildcards_become_anchored_regexes() {
        let re = regex::Regex::new(&format!("^(?:{})$", wildcard_regex("Person*"))).unwrap();
        assert!(re.is_match("Person_1") && re.is_match("Person") && !re.is_match("APerson"));
        let re = regex::Regex::new(&format!("^(?:{})$", wildcard_regex("a.b?"))).unwrap();
        assert!(re.is_match("a.bc") && !re.is_match("axbc"));
    }

    #[test]
    fn a_missing_server_is_a_clear_error() {
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let cfg = AirSimConfig {
            connect_attempts: 1,
            ..AirSimConfig::at(&format!("127.0.0.1:{port}"))
        };
        let e = AirSimSim::connect(&cfg).err().unwrap().to_string();
        assert!(
            e.contains(&format!("no AirSim server at 127.0.0.1:{port}")),
            "{e}"
        );
        assert!(e.contains("run `skyfollow serve`"), "{e}");
    }
}
