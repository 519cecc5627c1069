//! The backend-independent simulator contract.
//!
//! A backend owns a world with one drone and (usually) one person. The follow
//! task drives it with [`Simulator::reset`], [`Simulator::takeoff`],
//! [`Simulator::apply`] and [`Simulator::capture`], and never learns which
//! backend it talks to.

use glam::{Vec2, Vec3};
use std::sync::Arc;

/// A rigid pose in the world's NED frame. Angles in radians; yaw is about +z
/// (down), so positive yaw turns right, as in AirSim.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pose {
    pub position: Vec3,
    pub yaw: f32,
    pub pitch: f32,
    pub roll: f32,
}

impl Pose {
    /// Unit vector the body's x axis (forward) points along, in world NED.
    pub fn forward(&self) -> Vec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        Vec3::new(cp * cy, cp * sy, -sp)
    }
}

/// A body-frame velocity command, held for the duration given to
/// [`Simulator::apply`]. This is what an action of the follow task maps to.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct VelocityCommand {
    /// Forward speed along the body x axis, m/s.
    pub forward: f32,
    /// Vertical speed, m/s, NED: positive is down.
    pub vertical: f32,
    /// Yaw rate, rad/s, positive turns right.
    pub yaw_rate: f32,
}

/// Image types, numbered as AirSim numbers them (`airsim.ImageType`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum ImageType {
    /// RGB, u8.
    Scene = 0,
    /// Distance to the camera plane (z in camera coordinates), f32 metres.
    DepthPlanar = 1,
    /// Distance along the pixel's ray, f32 metres.
    DepthPerspective = 2,
    /// Object id per pixel, u8.
    Segmentation = 5,
}

impl ImageType {
    /// The AirSim number of this type.
    pub fn airsim_id(self) -> u8 {
        self as u8
    }
    /// The type for an AirSim number, if skyfollow renders it.
    pub fn from_airsim_id(id: i64) -> Option<Self> {
        match id {
            0 => Some(Self::Scene),
            1 => Some(Self::DepthPlanar),
            2 => Some(Self::DepthPerspective),
            5 => Some(Self::Segmentation),
            _ => None,
        }
    }
}

/// A row-major image of `height` rows of `width * channels` values.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Image<T> {
    pub width: usize,
    pub height: usize,
    pub channels: usize,
    pub data: Vec<T>,
}

impl<T: Copy + Default> Image<T> {
    pub fn new(width: usize, height: usize, channels: usize) -> Self {
        Self {
            width,
            height,
            channels,
            data: vec![T::default(); width * height * channels],
        }
    }
    /// Value at column `x`, row `y`, channel `c`.
    #[inline]
    pub fn at(&self, x: usize, y: usize, c: usize) -> T {
        self.data[(y * self.width + x) * self.channels + c]
    }
}

/// The pinhole camera every backend renders through.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraSpec {
    pub width: usize,
    pub height: usize,
    /// Horizontal field of view, radians (AirSim's default is 90 degrees).
    pub fov_h: f32,
}

impl CameraSpec {
    /// Focal length in pixels.
    pub fn focal_px(&self) -> f32 {
        (self.width as f32 / 2.0) / (self.fov_h / 2.0).tan()
    }
}

/// Collision state since the last reset.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CollisionState {
    pub has_collided: bool,
    /// Simulated time of the (first) collision, seconds.
    pub time: f64,
    /// Segmentation id of the object hit (0 = none).
    pub object_id: u8,
}

/// Kinematic state of the drone.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct VehicleState {
    pub pose: Pose,
    /// World-frame NED velocity, m/s.
    pub velocity: Vec3,
    /// Yaw rate, rad/s.
    pub yaw_rate: f32,
}

/// Everything a backend reports at one instant: the images asked for, the
/// drone, the collision state, and the person's ground truth when known.
#[derive(Clone, Debug, Default)]
pub struct Frame {
    /// Simulated time, seconds since reset.
    pub time: f64,
    /// The depth camera's spec (the Scene and Segmentation images may come
    /// at another size, through the embedded simulator's second camera with
    /// the same pose and field of view).
    pub camera: Option<CameraSpec>,
    pub depth_perspective: Option<Image<f32>>,
    pub depth_planar: Option<Image<f32>>,
    /// RGB, 3 channels.
    pub scene: Option<Image<u8>>,
    /// Object id per pixel; see [`Frame::person_id`].
    pub segmentation: Option<Image<u8>>,
    pub vehicle: VehicleState,
    pub collision: CollisionState,
    /// The person's ground-truth pose (feet position), when the backend knows it.
    pub person: Option<Pose>,
    /// The person's segmentation id, when the backend knows it.
    pub person_id: Option<u8>,
    /// What only a simulator knows (the embedded one: `None` from AirSim),
    /// for privileged teachers; never part of what a follower sees.
    pub truth: Option<Truth>,
}

/// The simulator's own knowledge at one instant, beyond the images: the
/// world's geometry, the flight model and the person's current motion. The
/// privileged planner (`--policy planner`) plans with it; followers never
/// read it (a real drone has none of it). It holds the person's *current*
/// velocity only, never their route or future positions, so a student can
/// in principle infer from its images what the teacher acts on.
#[derive(Clone, Debug, PartialEq)]
pub struct Truth {
    /// The world in place (shared, not copied, per frame).
    pub world: Arc<crate::World>,
    /// The drone's flight model (lags and acceleration limits).
    pub flight: crate::drone::FlightModel,
    /// The drone's collision radius, metres.
    pub drone_radius: f32,
    /// The drone's state (as in [`Frame::vehicle`]).
    pub drone: VehicleState,
    /// The person's horizontal velocity (NED, m/s), smoothed over about 0.1 s.
    pub person_velocity: Vec2,
}

impl Frame {
    /// The drone's horizontal distance to the person, metres, when the
    /// backend gave the person's pose.
    pub fn person_distance(&self) -> Option<f32> {
        let drone = self.vehicle.pose.position;
        self.person
            .map(|p| (p.position - drone).truncate().length())
    }
}

/// What can go wrong in a backend.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("world: {0}")]
    World(String),
    #[error("backend: {0}")]
    Backend(String),
    #[error("unsupported: {0}")]
    Unsupported(String),
}

pub type SimResult<T> = Result<T, SimError>;

/// A simulator backend: the embedded simulator or an AirSim server.
///
/// The contract, in order: `reset(seed)` puts the drone on the floor a few
/// metres behind the person, facing them; `takeoff()` lifts it to the start
/// altitude; then any number of `apply`/`capture` pairs. The same seed and
/// command sequence must give the same frames (exactly for the embedded
/// simulator).
pub trait Simulator {
    /// Start a new episode; all randomness of the episode flows from `seed`.
    fn reset(&mut self, seed: u64) -> SimResult<()>;
    /// Lift off to the start altitude (not agent-controlled).
    fn takeoff(&mut self) -> SimResult<()>;
    /// Hold `command` for `duration` seconds of simulated time.
    fn apply(&mut self, command: VelocityCommand, duration: f32) -> SimResult<()>;
    /// Render the requested images and report the state.
    fn capture(&mut self, requests: &[ImageType]) -> SimResult<Frame>;
    /// The camera the backend renders through.
    fn camera(&self) -> CameraSpec;
    /// Whether its frames carry [`Frame::truth`] (what the privileged
    /// planner needs): the embedded simulator's do, AirSim's do not.
    fn has_truth(&self) -> bool {
        false
    }
}

/// A boxed backend is a backend, so callers can pick one at run time
/// (`--backend embedded|airsim`) and still use generic code.
impl<S: Simulator + ?Sized> Simulator for Box<S> {
    fn reset(&mut self, seed: u64) -> SimResult<()> {
        (**self).reset(seed)
    }
    fn takeoff(&mut self) -> SimResult<()> {
        (**self).takeoff()
    }
    fn apply(&mut self, command: VelocityCommand, duration: f32) -> SimResult<()> {
        (**self).apply(command, duration)
    }
    fn capture(&mut self, requests: &[ImageType]) -> SimResult<Frame> {
        (**self).capture(requests)
    }
    fn camera(&self) -> CameraSpec {
        (**self).camera()
    }
    fn has_truth(&self) -> bool {
        (**self).has_truth()
    }
}
