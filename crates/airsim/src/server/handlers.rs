//! One function per AirSim method: parse the arguments, act on the world,
//! answer in AirSim's shapes. Errors are strings sent back as RPC errors.

use super::args::Args;
use super::detect::{self, wildcard};
use super::images;
use super::world::{Motion, ServedWorld, Vertical, Yaw, VEHICLE_NAME};
use crate::types::*;
use glam::Vec3;
use rmpv::Value;
use serde::Serialize;

/// A method's answer: the msgpack-encoded result, and when the answer must
/// wait for a motion to end (AirSim answers `*Async` moves then).
pub(crate) struct Answer {
    pub result: Vec<u8>,
    pub after_motion: Option<u64>,
}

fn now<T: Serialize + ?Sized>(v: &T) -> Result<Answer, String> {
    Ok(Answer {
        result: rmp_serde::to_vec_named(v).map_err(|e| e.to_string())?,
        after_motion: None,
    })
}

fn nil() -> Result<Answer, String> {
    now(&())
}

/// The server's protocol version (`getServerVersion`), as AirSim 1.8's.
pub const SERVER_VERSION: i64 = 1;
/// The oldest client version it accepts.
pub const MIN_CLIENT_VERSION: i64 = 1;
/// The version of skyfollow's own extensions (`skyfollowVersion`).
pub const EXTENSION_VERSION: i64 = 1;

/// The most simulated seconds one `simContinueForTime` may advance, so that
/// an absurd argument gets an error instead of occupying the world for hours.
pub const MAX_CONTINUE_S: f64 = 600.0;
/// The most images one `simGetImages` may ask for.
pub const MAX_IMAGE_REQUESTS: usize = 16;

/// Every method `skyfollow serve` answers.
pub const METHODS: &[&str] = &[
    "ping",
    "getServerVersion",
    "getMinRequiredClientVersion",
    "reset",
    "enableApiControl",
    "isApiControlEnabled",
    "armDisarm",
    "simPause",
    "simIsPaused",
    "simContinueForTime",
    "simContinueForFrames",
    "takeoff",
    "land",
    "moveByVelocity",
    "moveByVelocityBodyFrame",
    "moveByVelocityZ",
    "rotateByYawRate",
    "hover",
    "simGetImages",
    "simGetImage",
    "simGetCollisionInfo",
    "getMultirotorState",
    "simGetVehiclePose",
    "simSetVehiclePose",
    "simGetObjectPose",
    "simSetObjectPose",
    "simListSceneObjects",
    "simSetDetectionFilterRadius",
    "simAddDetectionFilterMeshName",
    "simClearDetectionMeshNames",
    "simGetDetections",
    "simSetTimeOfDay",
    "simGetCameraInfo",
    "simGetSegmentationObjectID",
    "simSetSegmentationObjectID",
    "listVehicles",
    crate::EXT_VERSION,
    crate::EXT_RESET,
];

fn vehicle(a: &mut Args, method: &str) -> Result<(), String> {
    let vn = a.str_or("vehicle_name", "")?;
    if vn.is_empty() || vn == VEHICLE_NAME {
        Ok(())
    } else {
        Err(format!(
            "{method}: no vehicle named {vn:?}; this server has one, \"\" or {VEHICLE_NAME:?}"
        ))
    }
}

fn need_control(w: &ServedWorld, method: &str) -> Result<(), String> {
    if w.api_control {
        Ok(())
    } else {
        Err(format!(
            "{method}: API control is not enabled for vehicle {VEHICLE_NAME:?}; call enableApiControl(True) first (again after each reset)"
        ))
    }
}

/// Handles one request. `Err` is the RPC error text.
pub(crate) fn handle(
    w: &mut ServedWorld,
    method: &str,
    params: Vec<Value>,
) -> Result<Answer, String> {
    let mut a = Args::new(method, params);
    let a = &mut a;
    match method {
        "ping" => now(&true),
        "getServerVersion" => now(&SERVER_VERSION),
        "getMinRequiredClientVersion" => now(&MIN_CLIENT_VERSION),
        "reset" => {
            let seed = w.seed;
            w.reset(seed).map_err(|e| format!("reset: {e}"))?;
            nil()
        }
        m if m.starts_with("skyfollow") && !w.extensions => Err(format!(
            "unknown method {m:?} (skyfollow's extensions are switched off)"
        )),
        m if m == crate::EXT_RESET => {
            let seed = a.num("seed")?;
            if !(seed >= 0.0 && seed.fract() == 0.0 && seed <= u64::MAX as f64) {
                return Err(format!("{m}: seed must be an unsigned integer, got {seed}"));
            }
            w.reset(seed as u64).map_err(|e| format!("{m}: {e}"))?;
            nil()
        }
        m if m == crate::EXT_VERSION => now(&EXTENSION_VERSION),
        "enableApiControl" => {
            w.api_control = a.bool("is_enabled")?;
            vehicle(a, method)?;
            nil()
        }
        "isApiControlEnabled" => {
            vehicle(a, method)?;
            now(&w.api_control)
        }
        "armDisarm" => {
            let arm = a.bool("arm")?;
            vehicle(a, method)?;
            w.armed = arm;
            now(&true)
        }
        "simPause" => {
            w.paused = a.bool("is_paused")?;
            nil()
        }
        "simIsPaused" => now(&w.paused),
        "simContinueForTime" => {
            let s = a.seconds("seconds")?;
            if s > MAX_CONTINUE_S {
                return Err(format!(
                    "simContinueForTime: {s} s is more than one call may advance ({MAX_CONTINUE_S} s); call it repeatedly"
                ));
            }
            w.advance(s);
            w.paused = true;
            nil()
        }
        "simContinueForFrames" => {
            let frames = a.int("frames")?;
            let most = (MAX_CONTINUE_S * w.sim.config().physics_hz as f64) as i64;
            if !(0..=most).contains(&frames) {
                return Err(format!(
                    "simContinueForFrames: frames must be in 0..={most} ({MAX_CONTINUE_S} s of physics steps), got {frames}"
                ));
            }
            w.advance(frames as f64 / w.sim.config().physics_hz as f64);
            w.paused = true;
            nil()
        }
        "takeoff" => {
            let timeout = a.num_or("timeout_sec", 20.0)?.max(0.0);
            vehicle(a, method)?;
            need_control(w, method)?;
            w.end_motion();
            if w.touched_down {
                // Back up from a `land`: climb like any motion.
                let z = w.origin.z - w.sim.config().start_altitude;
                return moving(w, Motion::to_altitude(z, timeout, false));
            }
            skyfollow_sim::Simulator::takeoff(&mut w.sim).map_err(|e| format!("takeoff: {e}"))?;
            now(&true)
        }
        "land" => {
            let timeout = a.num_or("timeout_sec", 60.0)?.max(0.0);
            vehicle(a, method)?;
            need_control(w, method)?;
            if w.landed() {
                return now(&true);
            }
            // Down to just above the start point (the floor counts as an
            // obstacle for the embedded drone once it has flown).
            let z = w.origin.z - 0.05;
            moving(w, Motion::to_altitude(z, timeout, true))
        }
        "moveByVelocity" | "moveByVelocityZ" | "moveByVelocityBodyFrame" => {
            velocity_move(w, method, a)
        }
        "rotateByYawRate" => {
            let rate = a.finite("yaw_rate")?;
            let duration = a.seconds("duration")?;
            vehicle(a, method)?;
            need_control(w, method)?;
            let m = Motion {
                forward: 0.0,
                vertical: Vertical::Speed(0.0),
                yaw: Yaw::Rate(rate.to_radians() as f32),
                remaining: duration,
                until_z: None,
                landing: false,
            };
            moving(w, m)
        }
        "hover" => {
            vehicle(a, method)?;
            need_control(w, method)?;
            w.end_motion();
            now(&true)
        }
        "simGetImages" => {
            let requests: Vec<ImageRequest> = a.value("requests")?;
            if requests.len() > MAX_IMAGE_REQUESTS {
                return Err(format!(
                    "simGetImages: {} requests in one call; at most {MAX_IMAGE_REQUESTS}",
                    requests.len()
                ));
            }
            vehicle(a, method)?;
            now(&images::get_images(w, &requests)?)
        }
        "simGetImage" => {
            let camera = a.str("camera_name")?;
            let t = a.int("image_type")?;
            vehicle(a, method)?;
            let req = ImageRequest {
                camera_name: camera,
                image_type: t as i32,
                pixels_as_float: false,
                compress: true,
            };
            let mut r = images::get_images(w, &[req])?;
            now(serde_bytes::Bytes::new(&r.remove(0).image_data_uint8))
        }
        "simGetCollisionInfo" => {
            vehicle(a, method)?;
            now(&collision_info(w))
        }
        "getMultirotorState" => {
            vehicle(a, method)?;
            now(&multirotor_state(w))
        }
        "simGetVehiclePose" => {
            vehicle(a, method)?;
            now(&Pose::from_sim(&w.vehicle_pose()))
        }
        "simSetVehiclePose" => {
            let pose: Pose = a.value("pose")?;
            a.bool_or("ignore_collision", true)?;
            vehicle(a, method)?;
            set_vehicle_pose(w, pose);
            nil()
        }
        "simGetObjectPose" => {
            let name = a.str("object_name")?;
            let pose = detect::scene_objects(w)
                .into_iter()
                .find(|o| o.name == name)
                .map_or(Pose::nan(), |o| Pose::from_sim(&o.pose));
            now(&pose)
        }
        "simSetObjectPose" => {
            a.str("object_name")?;
            a.value::<Pose>("pose")?;
            a.bool_or("teleport", true)?;
            // Objects of the embedded worlds do not move at a client's wish
            // (the person follows its route): AirSim answers false then.
            now(&false)
        }
        "simListSceneObjects" => {
            let re = a.str_or("name_regex", ".*")?;
            let re = regex::Regex::new(&format!("^(?:{re})$")).map_err(|e| {
                format!("simListSceneObjects: {re:?} is not a valid regular expression: {e}")
            })?;
            let names: Vec<String> = detect::scene_objects(w)
                .into_iter()
                .map(|o| o.name)
                .filter(|n| re.is_match(n))
                .collect();
            now(&names)
        }
        "simSetDetectionFilterRadius"
        | "simAddDetectionFilterMeshName"
        | "simClearDetectionMeshNames" => detection_filter(w, method, a),
        "simGetDetections" => {
            let camera = a.str("camera_name")?;
            images::check_camera(method, &camera)?;
            let t = a.int("image_type")?;
            vehicle(a, method)?;
            now(&detect::detections(w, &camera, t).map_err(|e| format!("{method}: {e}"))?)
        }
        "simSetTimeOfDay" => {
            // The embedded worlds have one fixed light; accepted, no effect.
            a.bool("is_enabled")?;
            nil()
        }
        "simGetCameraInfo" => {
            let camera = a.str("camera_name")?;
            images::check_camera(method, &camera)?;
            vehicle(a, method)?;
            let info = CameraInfo {
                pose: Pose::from_sim(&w.vehicle_pose()),
                fov: w.sim.config().fov_deg,
                proj_mat: ProjectionMatrix::default(),
            };
            now(&info)
        }
        "simGetSegmentationObjectID" => {
            let name = a.str("mesh_name")?;
            let id = detect::scene_objects(w)
                .into_iter()
                .find(|o| o.name.eq_ignore_ascii_case(&name))
                .map_or(-1, |o| o.segmentation_id as i64);
            now(&id)
        }
        "simSetSegmentationObjectID" => {
            a.str("mesh_name")?;
            a.int("object_id")?;
            // Ids are fixed by the world file.
            now(&false)
        }
        "listVehicles" => now(&[VEHICLE_NAME]),
        _ => Err(format!(
            "unknown method {method:?}: skyfollow serve answers {}",
            METHODS.join(", ")
        )),
    }
}

fn moving(w: &mut ServedWorld, m: Motion) -> Result<Answer, String> {
    let seq = w.start_motion(m);
    Ok(Answer {
        after_motion: Some(seq),
        ..now(&true)?
    })
}

fn velocity_move(w: &mut ServedWorld, method: &str, a: &mut Args) -> Result<Answer, String> {
    let vx = a.finite("vx")? as f32;
    let vy = a.finite("vy")? as f32;
    let vz_or_z = a.finite(if method == "moveByVelocityZ" {
        "z"
    } else {
        "vz"
    })? as f32;
    let duration = a.seconds("duration")?;
    let drivetrain = a.int_or("drivetrain", drivetrain::MAX_DEGREE_OF_FREEDOM as i64)?;
    let yaw_mode: YawMode = a.value_or("yaw_mode", YawMode::default())?;
    vehicle(a, method)?;
    need_control(w, method)?;
    if !yaw_mode.yaw_or_rate.is_finite() {
        return Err(format!(
            "{method}: yaw_mode.yaw_or_rate must be finite, got {}",
            yaw_mode.yaw_or_rate
        ));
    }
    let yaw_now = w.sim.drone_state().pose.yaw;
    let body = method == "moveByVelocityBodyFrame";
    // Horizontal velocity in the body frame (forward, right).
    let (forward, lateral) = if body {
        (vx, vy)
    } else {
        let (s, c) = yaw_now.sin_cos();
        (c * vx + s * vy, -s * vx + c * vy)
    };
    let speed = Vec3::new(vx, vy, 0.0).length();
    let mut yaw = if yaw_mode.is_rate {
        Yaw::Rate(yaw_mode.yaw_or_rate.to_radians() as f32)
    } else {
        Yaw::To(yaw_mode.yaw_or_rate.to_radians() as f32)
    };
    let mut forward = forward;
    if drivetrain == drivetrain::FORWARD_ONLY as i64 && speed > 1e-6 {
        // Nose along the travel direction, as AirSim's ForwardOnly.
        let travel = if body {
            yaw_now + vy.atan2(vx)
        } else {
            vy.atan2(vx)
        };
        yaw = Yaw::To(travel);
        forward = speed;
    } else if drivetrain != drivetrain::MAX_DEGREE_OF_FREEDOM as i64 {
        return Err(format!("{method}: drivetrain must be 0 (MaxDegreeOfFreedom) or 1 (ForwardOnly), got {drivetrain}"));
    } else if lateral.abs() > 1e-3 + 1e-3 * speed {
        return Err(format!(
            "{method}: the embedded drone cannot fly sideways (lateral {lateral:.3} m/s at yaw {:.1} deg); \
             fly along the heading, use drivetrain ForwardOnly (1), or moveByVelocityBodyFrame with vy = 0",
            yaw_now.to_degrees()
        ));
    }
    let vertical = if method == "moveByVelocityZ" {
        Vertical::HoldZ(vz_or_z + w.origin.z)
    } else {
        Vertical::Speed(vz_or_z)
    };
    moving(
        w,
        Motion {
            forward,
            vertical,
            yaw,
            remaining: duration,
            until_z: None,
            landing: false,
        },
    )
}

fn detection_filter(w: &mut ServedWorld, method: &str, a: &mut Args) -> Result<Answer, String> {
    let camera = a.str("camera_name")?;
    images::check_camera(method, &camera)?;
    let t = a.int("image_type")?;
    let key = (camera, t);
    match method {
        "simSetDetectionFilterRadius" => {
            let cm = a.finite("radius_cm")?;
            if cm < 0.0 {
                return Err(format!("{method}: radius_cm must be >= 0, got {cm}"));
            }
            vehicle(a, method)?;
            w.filters.entry(key).or_default().radius_m = (cm / 100.0) as f32;
        }
        "simAddDetectionFilterMeshName" => {
            let mesh = a.str("mesh_name")?;
            vehicle(a, method)?;
            let p = wildcard(&mesh).map_err(|e| format!("{method}: {e}"))?;
            w.filters.entry(key).or_default().meshes.push(p);
        }
        _ => {
            vehicle(a, method)?;
            if let Some(f) = w.filters.get_mut(&key) {
                f.meshes.clear();
            }
        }
    }
    nil()
}

fn collision_info(w: &ServedWorld) -> CollisionInfo {
    let c = w.sim.collision();
    if !c.has_collided {
        return CollisionInfo::default();
    }
    let p = Vector3r::from_glam(w.vehicle_pose().position);
    let name = detect::scene_objects(w)
        .into_iter()
        .find(|o| o.segmentation_id == c.object_id)
        .map(|o| o.name)
        .unwrap_or_default();
    CollisionInfo {
        has_collided: true,
        normal: Vector3r::default(),
        impact_point: p,
        position: p,
        penetration_depth: 0.0,
        time_stamp: w.collision_ns(c.time),
        object_name: name,
        object_id: c.object_id as i32,
    }
}

fn multirotor_state(w: &ServedWorld) -> MultirotorState {
    let s = w.sim.drone_state();
    let pose = Pose::from_sim(&w.vehicle_pose());
    MultirotorState {
        collision: collision_info(w),
        kinematics_estimated: KinematicsState {
            position: pose.position,
            orientation: pose.orientation,
            linear_velocity: Vector3r::from_glam(s.velocity),
            angular_velocity: Vector3r::new(0.0, 0.0, s.yaw_rate),
            ..Default::default()
        },
        gps_location: detect::geo_point(s.pose.position),
        timestamp: w.now_ns(),
        landed_state: if w.landed() {
            landed_state::LANDED
        } else {
            landed_state::FLYING
        },
        rc_data: RCData::default(),
    }
}

fn set_vehicle_pose(w: &mut ServedWorld, pose: Pose) {
    let mut p = w.sim.drone_state().pose;
    let world = pose.position.to_glam() + w.origin;
    for (dst, src) in [
        (&mut p.position.x, world.x),
        (&mut p.position.y, world.y),
        (&mut p.position.z, world.z),
    ] {
        if src.is_finite() {
            *dst = src;
        }
    }
    if pose.orientation.is_finite() {
        p.yaw = pose.orientation.to_euler().2;
    }
    w.end_motion();
    w.sim.set_drone_pose(p);
}
