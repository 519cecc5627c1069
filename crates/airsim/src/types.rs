//! AirSim's structs as they travel: msgpack maps keyed by AirSim's attribute
//! names (`x_val`, `has_collided`, `box2D`, ...).
//!
//! Reading is lenient the way AirSim's peers need it: keys in any order,
//! unknown keys ignored, missing keys take the Python client's class
//! defaults, and every number may arrive as an int or a float (the Python
//! client sends `takeoff(20)` and `Vector3r(5, 6, -7)` as ints).

use serde::{Deserialize, Serialize};
use serde_bytes::ByteBuf;

/// AirSim's `ImageType` numbers.
pub mod image_type {
    /// RGB as the eye sees it.
    pub const SCENE: i32 = 0;
    /// Distance to the camera plane, metres (as floats).
    pub const DEPTH_PLANAR: i32 = 1;
    /// Distance along each pixel's ray, metres (as floats).
    pub const DEPTH_PERSPECTIVE: i32 = 2;
    /// Depth scaled for viewing (not rendered by `skyfollow serve`).
    pub const DEPTH_VIS: i32 = 3;
    /// Normalised disparity (not rendered by `skyfollow serve`).
    pub const DISPARITY_NORMALIZED: i32 = 4;
    /// Each object's segmentation id, drawn as its palette colour.
    pub const SEGMENTATION: i32 = 5;
    /// Surface normals (not rendered by `skyfollow serve`).
    pub const SURFACE_NORMALS: i32 = 6;
    /// Infrared (not rendered by `skyfollow serve`).
    pub const INFRARED: i32 = 7;
}

/// AirSim's `DrivetrainType`.
pub mod drivetrain {
    /// Yaw follows the yaw mode alone, whatever the direction of travel.
    pub const MAX_DEGREE_OF_FREEDOM: i32 = 0;
    /// The vehicle turns to face its direction of travel.
    pub const FORWARD_ONLY: i32 = 1;
}

/// AirSim's `LandedState`.
pub mod landed_state {
    /// On the ground.
    pub const LANDED: i32 = 0;
    /// Airborne.
    pub const FLYING: i32 = 1;
}

/// AirSim's `Vector2r`: a 2-D vector (image pixels in a [`Box2D`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Vector2r {
    /// First component (the image column in a [`Box2D`]).
    pub x_val: f32,
    /// Second component (the image row in a [`Box2D`]).
    pub y_val: f32,
}

/// AirSim's `Vector3r`: a 3-D vector on NED axes (x north, y east, z down);
/// the field holding it gives the unit.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Vector3r {
    /// North (x) component.
    pub x_val: f32,
    /// East (y) component.
    pub y_val: f32,
    /// Down (z) component.
    pub z_val: f32,
}

impl Vector3r {
    /// The vector `(x, y, z)`.
    pub fn new(x: f32, y: f32, z: f32) -> Self {
        Self {
            x_val: x,
            y_val: y,
            z_val: z,
        }
    }
    /// All NaN: AirSim's value for "no such object".
    pub fn nan() -> Self {
        Self::new(f32::NAN, f32::NAN, f32::NAN)
    }
    /// As a `glam` vector, the same axes.
    pub fn to_glam(self) -> glam::Vec3 {
        glam::Vec3::new(self.x_val, self.y_val, self.z_val)
    }
    /// From a `glam` vector, the same axes.
    pub fn from_glam(v: glam::Vec3) -> Self {
        Self::new(v.x, v.y, v.z)
    }
    /// Whether no component is NaN or infinite.
    pub fn is_finite(&self) -> bool {
        self.x_val.is_finite() && self.y_val.is_finite() && self.z_val.is_finite()
    }
}

/// A rotation as AirSim sends it (`w_val` first from C++, last from Python;
/// order is irrelevant in a map). Missing keys give the identity.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Quaternionr {
    /// Scalar part.
    pub w_val: f32,
    /// Vector part along x.
    pub x_val: f32,
    /// Vector part along y.
    pub y_val: f32,
    /// Vector part along z.
    pub z_val: f32,
}

impl Default for Quaternionr {
    fn default() -> Self {
        Self {
            w_val: 1.0,
            x_val: 0.0,
            y_val: 0.0,
            z_val: 0.0,
        }
    }
}

impl Quaternionr {
    /// AirSim's `to_quaternion(pitch, roll, yaw)` (radians): yaw about z
    /// (down), then pitch about y, then roll about x.
    pub fn from_euler(pitch: f32, roll: f32, yaw: f32) -> Self {
        let (t1, t0) = (yaw * 0.5).sin_cos();
        let (t3, t2) = (roll * 0.5).sin_cos();
        let (t5, t4) = (pitch * 0.5).sin_cos();
        Self {
            w_val: t0 * t2 * t4 + t1 * t3 * t5,
            x_val: t0 * t3 * t4 - t1 * t2 * t5,
            y_val: t0 * t2 * t5 + t1 * t3 * t4,
            z_val: t1 * t2 * t4 - t0 * t3 * t5,
        }
    }

    /// AirSim's `to_eularian_angles(q)`: `(pitch, roll, yaw)` in radians.
    pub fn to_euler(&self) -> (f32, f32, f32) {
        let Quaternionr {
            w_val: w,
            x_val: x,
            y_val: y,
            z_val: z,
        } = *self;
        let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
        let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
        let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
        (pitch, roll, yaw)
    }

    /// All NaN: AirSim's value for "no such object".
    pub fn nan() -> Self {
        Self {
            w_val: f32::NAN,
            x_val: f32::NAN,
            y_val: f32::NAN,
            z_val: f32::NAN,
        }
    }
    /// Whether no component is NaN or infinite.
    pub fn is_finite(&self) -> bool {
        self.w_val.is_finite()
            && self.x_val.is_finite()
            && self.y_val.is_finite()
            && self.z_val.is_finite()
    }
}

/// AirSim's `Pose`: a position and an orientation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Pose {
    /// NED position, metres.
    pub position: Vector3r,
    /// Orientation (AirSim's quaternion convention).
    pub orientation: Quaternionr,
}

impl Pose {
    /// AirSim's answer for an object that does not exist: all NaN.
    pub fn nan() -> Self {
        Self {
            position: Vector3r::nan(),
            orientation: Quaternionr::nan(),
        }
    }
    /// From skyfollow's pose (Euler angles in radians) to AirSim's.
    pub fn from_sim(p: &skyfollow_sim::Pose) -> Self {
        Self {
            position: Vector3r::from_glam(p.position),
            orientation: Quaternionr::from_euler(p.pitch, p.roll, p.yaw),
        }
    }
    /// From AirSim's pose to skyfollow's (yaw, pitch, roll in radians).
    pub fn to_sim(&self) -> skyfollow_sim::Pose {
        let (pitch, roll, yaw) = self.orientation.to_euler();
        skyfollow_sim::Pose {
            position: self.position.to_glam(),
            yaw,
            pitch,
            roll,
        }
    }
}

/// AirSim's `GeoPoint`: a position on the globe.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct GeoPoint {
    /// Degrees north.
    pub latitude: f64,
    /// Degrees east.
    pub longitude: f64,
    /// Metres above sea level.
    pub altitude: f32,
}

/// How a move command steers yaw: `yaw_or_rate` is a rate in deg/s when
/// `is_rate`, else an absolute yaw in degrees.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct YawMode {
    /// `yaw_or_rate` is a rate (deg/s) rather than an absolute yaw (deg).
    pub is_rate: bool,
    /// f64 so that a yaw rate in rad/s (f32) survives the trip through
    /// degrees bit for bit.
    pub yaw_or_rate: f64,
}

impl Default for YawMode {
    fn default() -> Self {
        Self {
            is_rate: true,
            yaw_or_rate: 0.0,
        }
    }
}

/// One entry of `simGetImages`' request list.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ImageRequest {
    /// Camera to render through (`"0"` is the front camera).
    pub camera_name: String,
    /// What to render: an [`image_type`] number.
    #[serde(deserialize_with = "lenient::int")]
    pub image_type: i32,
    /// Ask for `image_data_float` (depth types) instead of bytes.
    pub pixels_as_float: bool,
    /// Ask for PNG bytes instead of raw pixels.
    pub compress: bool,
}

/// One image. `image_data_uint8` holds `height*width*3` bytes (or PNG bytes
/// when `compress`), `image_data_float` `height*width` floats when
/// `pixels_as_float`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ImageResponse {
    /// Raw pixels, 3 bytes each (Scene in AirSim's BGR order), or PNG bytes
    /// when `compress`; empty for float images.
    #[serde(deserialize_with = "lenient::bytes")]
    pub image_data_uint8: ByteBuf,
    /// One float per pixel (metres for depth) when `pixels_as_float`.
    pub image_data_float: Vec<f32>,
    /// Where the camera was, NED metres.
    pub camera_position: Vector3r,
    /// The camera that rendered it.
    pub camera_name: String,
    /// How the camera was turned.
    pub camera_orientation: Quaternionr,
    /// Simulated time of the render, nanoseconds.
    #[serde(deserialize_with = "lenient::int")]
    pub time_stamp: u64,
    /// Server remark (empty when all went well).
    pub message: String,
    /// Whether the pixels are in `image_data_float`.
    pub pixels_as_float: bool,
    /// Whether `image_data_uint8` is PNG.
    pub compress: bool,
    /// Image width, pixels.
    #[serde(deserialize_with = "lenient::int")]
    pub width: u32,
    /// Image height, pixels.
    #[serde(deserialize_with = "lenient::int")]
    pub height: u32,
    /// The [`image_type`] rendered.
    #[serde(deserialize_with = "lenient::int")]
    pub image_type: i32,
}

/// The latest collision since the last `reset`. AirSim never clears
/// `has_collided` before a reset: compare `time_stamp`s to see a new one.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CollisionInfo {
    /// Whether the vehicle has hit anything since the last reset.
    pub has_collided: bool,
    /// Surface normal at the impact (`skyfollow serve`: zero).
    pub normal: Vector3r,
    /// Where the impact was, NED metres.
    pub impact_point: Vector3r,
    /// The vehicle's position at the impact, NED metres.
    pub position: Vector3r,
    /// How deep the vehicle went into the object, metres.
    pub penetration_depth: f32,
    /// Nanoseconds.
    #[serde(deserialize_with = "lenient::int")]
    pub time_stamp: u64,
    /// Name of the object hit.
    pub object_name: String,
    /// -1 means none.
    #[serde(deserialize_with = "lenient::int")]
    pub object_id: i32,
}

impl Default for CollisionInfo {
    fn default() -> Self {
        Self {
            has_collided: false,
            normal: Vector3r::default(),
            impact_point: Vector3r::default(),
            position: Vector3r::default(),
            penetration_depth: 0.0,
            time_stamp: 0,
            object_name: String::new(),
            object_id: -1,
        }
    }
}

/// The vehicle's motion (`getMultirotorState().kinematics_estimated`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct KinematicsState {
    /// NED position, metres.
    pub position: Vector3r,
    /// Orientation.
    pub orientation: Quaternionr,
    /// World-frame NED velocity, m/s.
    pub linear_velocity: Vector3r,
    /// Body rates, rad/s (`z_val` is the yaw rate).
    pub angular_velocity: Vector3r,
    /// World-frame acceleration, m/s^2.
    pub linear_acceleration: Vector3r,
    /// Angular acceleration, rad/s^2.
    pub angular_acceleration: Vector3r,
}

/// RC input as the C++ server sends it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RCData {
    /// When the RC input was read, nanoseconds.
    #[serde(deserialize_with = "lenient::int")]
    pub timestamp: u64,
    /// Pitch stick input.
    pub pitch: f32,
    /// Roll stick input.
    pub roll: f32,
    /// Throttle stick input.
    pub throttle: f32,
    /// Yaw stick input.
    pub yaw: f32,
    /// Left auxiliary axis.
    pub left_z: f32,
    /// Right auxiliary axis.
    pub right_z: f32,
    /// Switch positions, one bit each.
    #[serde(deserialize_with = "lenient::int")]
    pub switches: u32,
    /// The controller's vendor id.
    pub vendor_id: String,
    /// Whether an RC controller was set up.
    pub is_initialized: bool,
    /// Whether this reading is usable.
    pub is_valid: bool,
}

/// `getMultirotorState`, with exactly the keys the C++ server sends.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct MultirotorState {
    /// The latest collision since the last reset.
    pub collision: CollisionInfo,
    /// Position, orientation and velocities.
    pub kinematics_estimated: KinematicsState,
    /// The position as latitude, longitude and altitude.
    pub gps_location: GeoPoint,
    /// Simulated time of the state, nanoseconds.
    #[serde(deserialize_with = "lenient::int")]
    pub timestamp: u64,
    /// A [`landed_state`] number.
    #[serde(deserialize_with = "lenient::int")]
    pub landed_state: i32,
    /// RC input (defaults from `skyfollow serve`).
    pub rc_data: RCData,
}

/// AirSim's `Box2D`: an axis-aligned box in image pixels.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Box2D {
    /// Top-left corner.
    pub min: Vector2r,
    /// Bottom-right corner.
    pub max: Vector2r,
}

/// AirSim's `Box3D`: an axis-aligned box in metres.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Box3D {
    /// Corner with the smallest coordinates.
    pub min: Vector3r,
    /// Corner with the largest coordinates.
    pub max: Vector3r,
}

/// One of `simGetDetections`' answers: `box2D` in pixels of the camera
/// image, `box3D` and `relative_pose` relative to the camera.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DetectionInfo {
    /// The detected mesh's name.
    pub name: String,
    /// Where it is on the globe.
    pub geo_point: GeoPoint,
    /// Its box in the camera image, pixels.
    #[serde(rename = "box2D")]
    pub box2d: Box2D,
    /// Its box relative to the camera, metres.
    #[serde(rename = "box3D")]
    pub box3d: Box3D,
    /// Its pose relative to the camera.
    pub relative_pose: Pose,
}

/// A camera's 4x4 projection matrix, row by row.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ProjectionMatrix {
    /// The rows.
    pub matrix: Vec<Vec<f32>>,
}

/// `simGetCameraInfo`: the camera's pose and horizontal FOV in degrees.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CameraInfo {
    /// The camera's pose.
    pub pose: Pose,
    /// Horizontal field of view, degrees.
    pub fov: f32,
    /// The camera's projection matrix.
    pub proj_mat: ProjectionMatrix,
}

/// Deserialisers that accept what AirSim's peers actually send.
pub mod lenient {
    use serde::de::{self, Deserializer, SeqAccess, Visitor};
    use serde_bytes::ByteBuf;
    use std::fmt;
    use std::marker::PhantomData;

    /// An integer that may arrive as a float with no fractional part.
    pub fn int<'de, D, T>(d: D) -> Result<T, D::Error>
    where
        D: Deserializer<'de>,
        T: TryFrom<i64> + TryFrom<u64>,
    {
        struct V<T>(PhantomData<T>);
        impl<T: TryFrom<i64> + TryFrom<u64>> Visitor<'_> for V<T> {
            type Value = T;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                write!(f, "an integer of type {}", std::any::type_name::<T>())
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<T, E> {
                T::try_from(v).map_err(|_| {
                    E::custom(format!(
                        "{v} is out of range for {}",
                        std::any::type_name::<T>()
                    ))
                })
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<T, E> {
                T::try_from(v).map_err(|_| {
                    E::custom(format!(
                        "{v} is out of range for {}",
                        std::any::type_name::<T>()
                    ))
                })
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<T, E> {
                if v.fract() == 0.0 && v.abs() < 9.0e15 {
                    self.visit_i64(v as i64)
                } else {
                    Err(E::custom(format!("expected an integer, got {v}")))
                }
            }
            fn visit_f32<E: de::Error>(self, v: f32) -> Result<T, E> {
                self.visit_f64(v as f64)
            }
        }
        d.deserialize_any(V(PhantomData))
    }

    /// Bytes sent as msgpack bin, str (old servers) or an array of ints.
    pub fn bytes<'de, D: Deserializer<'de>>(d: D) -> Result<ByteBuf, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = ByteBuf;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("bytes (bin, str or an array of integers)")
            }
            fn visit_bytes<E: de::Error>(self, v: &[u8]) -> Result<ByteBuf, E> {
                Ok(ByteBuf::from(v.to_vec()))
            }
            fn visit_byte_buf<E: de::Error>(self, v: Vec<u8>) -> Result<ByteBuf, E> {
                Ok(ByteBuf::from(v))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<ByteBuf, E> {
                Ok(ByteBuf::from(v.as_bytes().to_vec()))
            }
            fn visit_u64<E: de::Error>(self, _v: u64) -> Result<ByteBuf, E> {
                // The Python class default (`np.uint8(0)`): no bytes.
                Ok(ByteBuf::new())
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<ByteBuf, A::Error> {
                let mut out = Vec::with_capacity(seq.size_hint().unwrap_or(0).min(1 << 20));
                while let Some(b) = seq.next_element::<u8>()? {
                    out.push(b);
                }
                Ok(ByteBuf::from(out))
            }
        }
        d.deserialize_any(V)
    }
}

#[cfg(test)]
mod tests;
