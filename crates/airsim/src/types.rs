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
    pub const SCENE: i32 = 0;
    pub const DEPTH_PLANAR: i32 = 1;
    pub const DEPTH_PERSPECTIVE: i32 = 2;
    pub const DEPTH_VIS: i32 = 3;
    pub const DISPARITY_NORMALIZED: i32 = 4;
    pub const SEGMENTATION: i32 = 5;
    pub const SURFACE_NORMALS: i32 = 6;
    pub const INFRARED: i32 = 7;
}

/// AirSim's `DrivetrainType`.
pub mod drivetrain {
    pub const MAX_DEGREE_OF_FREEDOM: i32 = 0;
    pub const FORWARD_ONLY: i32 = 1;
}

/// AirSim's `LandedState`.
pub mod landed_state {
    pub const LANDED: i32 = 0;
    pub const FLYING: i32 = 1;
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Vector2r {
    pub x_val: f32,
    pub y_val: f32,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Vector3r {
    pub x_val: f32,
    pub y_val: f32,
    pub z_val: f32,
}

impl Vector3r {
    pub fn new(x: f32, y: f32, z: f32) -> Self {
        Self {
            x_val: x,
            y_val: y,
            z_val: z,
        }
    }
    pub fn nan() -> Self {
        Self::new(f32::NAN, f32::NAN, f32::NAN)
    }
    pub fn to_glam(self) -> glam::Vec3 {
        glam::Vec3::new(self.x_val, self.y_val, self.z_val)
    }
    pub fn from_glam(v: glam::Vec3) -> Self {
        Self::new(v.x, v.y, v.z)
    }
    pub fn is_finite(&self) -> bool {
        self.x_val.is_finite() && self.y_val.is_finite() && self.z_val.is_finite()
    }
}

/// A rotation as AirSim sends it (`w_val` first from C++, last from Python;
/// order is irrelevant in a map). Missing keys give the identity.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Quaternionr {
    pub w_val: f32,
    pub x_val: f32,
    pub y_val: f32,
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

    pub fn nan() -> Self {
        Self {
            w_val: f32::NAN,
            x_val: f32::NAN,
            y_val: f32::NAN,
            z_val: f32::NAN,
        }
    }
    pub fn is_finite(&self) -> bool {
        self.w_val.is_finite()
            && self.x_val.is_finite()
            && self.y_val.is_finite()
            && self.z_val.is_finite()
    }
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Pose {
    pub position: Vector3r,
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
    pub fn from_sim(p: &skyfollow_sim::Pose) -> Self {
        Self {
            position: Vector3r::from_glam(p.position),
            orientation: Quaternionr::from_euler(p.pitch, p.roll, p.yaw),
        }
    }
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

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct GeoPoint {
    pub latitude: f64,
    pub longitude: f64,
    pub altitude: f32,
}

/// How a move command steers yaw: `yaw_or_rate` is a rate in deg/s when
/// `is_rate`, else an absolute yaw in degrees.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct YawMode {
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

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ImageRequest {
    pub camera_name: String,
    #[serde(deserialize_with = "lenient::int")]
    pub image_type: i32,
    pub pixels_as_float: bool,
    pub compress: bool,
}

/// One image. `image_data_uint8` holds `height*width*3` bytes (or PNG bytes
/// when `compress`), `image_data_float` `height*width` floats when
/// `pixels_as_float`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ImageResponse {
    #[serde(deserialize_with = "lenient::bytes")]
    pub image_data_uint8: ByteBuf,
    pub image_data_float: Vec<f32>,
    pub camera_position: Vector3r,
    pub camera_name: String,
    pub camera_orientation: Quaternionr,
    #[serde(deserialize_with = "lenient::int")]
    pub time_stamp: u64,
    pub message: String,
    pub pixels_as_float: bool,
    pub compress: bool,
    #[serde(deserialize_with = "lenient::int")]
    pub width: u32,
    #[serde(deserialize_with = "lenient::int")]
    pub height: u32,
    #[serde(deserialize_with = "lenient::int")]
    pub image_type: i32,
}

/// The latest collision since the last `reset`. AirSim never clears
/// `has_collided` before a reset: compare `time_stamp`s to see a new one.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CollisionInfo {
    pub has_collided: bool,
    pub normal: Vector3r,
    pub impact_point: Vector3r,
    pub position: Vector3r,
    pub penetration_depth: f32,
    /// Nanoseconds.
    #[serde(deserialize_with = "lenient::int")]
    pub time_stamp: u64,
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

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct KinematicsState {
    pub position: Vector3r,
    pub orientation: Quaternionr,
    pub linear_velocity: Vector3r,
    pub angular_velocity: Vector3r,
    pub linear_acceleration: Vector3r,
    pub angular_acceleration: Vector3r,
}

/// RC input as the C++ server sends it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RCData {
    #[serde(deserialize_with = "lenient::int")]
    pub timestamp: u64,
    pub pitch: f32,
    pub roll: f32,
    pub throttle: f32,
    pub yaw: f32,
    pub left_z: f32,
    pub right_z: f32,
    #[serde(deserialize_with = "lenient::int")]
    pub switches: u32,
    pub vendor_id: String,
    pub is_initialized: bool,
    pub is_valid: bool,
}

/// `getMultirotorState`, with exactly the keys the C++ server sends.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct MultirotorState {
    pub collision: CollisionInfo,
    pub kinematics_estimated: KinematicsState,
    pub gps_location: GeoPoint,
    #[serde(deserialize_with = "lenient::int")]
    pub timestamp: u64,
    #[serde(deserialize_with = "lenient::int")]
    pub landed_state: i32,
    pub rc_data: RCData,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Box2D {
    pub min: Vector2r,
    pub max: Vector2r,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Box3D {
    pub min: Vector3r,
    pub max: Vector3r,
}

/// One of `simGetDetections`' answers: `box2D` in pixels of the camera
/// image, `box3D` and `relative_pose` relative to the camera.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DetectionInfo {
    pub name: String,
    pub geo_point: GeoPoint,
    #[serde(rename = "box2D")]
    pub box2d: Box2D,
    #[serde(rename = "box3D")]
    pub box3d: Box3D,
    pub relative_pose: Pose,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ProjectionMatrix {
    pub matrix: Vec<Vec<f32>>,
}

/// `simGetCameraInfo`: the camera's pose and horizontal FOV in degrees.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CameraInfo {
    pub pose: Pose,
    pub fov: f32,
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
