//! [`AirSimClient`]: typed calls to an AirSim (or `skyfollow serve`) server,
//! with the wire names and argument order of the official Python client
//! (airsim 1.8.1).

use crate::config::AirSimConfig;
use crate::rpc::{from_value, to_value, Connection, Limits, Message, RpcError};
use crate::types::*;
use rmpv::Value;
use serde::de::DeserializeOwned;
use std::collections::{HashMap, HashSet};
use std::net::{SocketAddr, TcpStream, ToSocketAddrs};
use std::time::Duration;

/// AirSim's velocity moves; all take `(v0, v1, v2, duration, drivetrain,
/// yaw_mode, vehicle_name)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VelocityMove {
    /// `moveByVelocity`: `v` is a world-frame NED velocity, m/s.
    World,
    /// `moveByVelocityBodyFrame`: `v` is (forward, right, down), m/s.
    Body,
    /// `moveByVelocityZ`: `v` is world (north, east) m/s and a NED altitude z, m.
    WorldAtZ,
}

impl VelocityMove {
    /// The wire name.
    pub fn method(self) -> &'static str {
        match self {
            VelocityMove::World => "moveByVelocity",
            VelocityMove::Body => "moveByVelocityBodyFrame",
            VelocityMove::WorldAtZ => "moveByVelocityZ",
        }
    }
}

/// The request id of a call sent with [`AirSimClient::send`] whose answer has
/// not been collected yet.
#[derive(Debug, PartialEq, Eq, Hash)]
#[must_use = "collect the answer with AirSimClient::wait or drop it with AirSimClient::forget"]
pub struct Pending {
    id: u32,
    method: String,
}

/// A connection to an AirSim RPC server.
///
/// Calls block until answered or timed out. When the connection breaks, the
/// failing call returns the error and the next call reconnects (with
/// back-off); calls are never silently repeated, because moves are not
/// idempotent.
pub struct AirSimClient {
    cfg: AirSimConfig,
    addr: SocketAddr,
    conn: Option<Connection>,
    next_id: u32,
    /// Answers that arrived for pending calls other than the one awaited.
    stash: HashMap<u32, (Value, Value)>,
    /// Ids whose answers are to be dropped on arrival.
    forgotten: HashSet<u32>,
}

/// msgpack-rpc-python wraps ids back to 0 after 2^30; so do we.
const MAX_ID: u32 = 1 << 30;
/// The client version the Python client reports (`getClientVersion`).
pub const CLIENT_VERSION: i64 = 1;

fn secs(s: f64) -> Duration {
    Duration::from_secs_f64(s)
}

impl AirSimClient {
    /// Connects to `cfg.addr` (with `cfg`'s timeouts, retries and back-off).
    /// The error names the address and says what to do when nothing listens.
    pub fn connect(cfg: AirSimConfig) -> Result<AirSimClient, RpcError> {
        cfg.validate().map_err(|m| RpcError::Io {
            context: "airsim client configuration".into(),
            cause: std::io::Error::new(std::io::ErrorKind::InvalidInput, m),
        })?;
        let addr = resolve(&cfg.addr)?;
        let mut client = AirSimClient {
            cfg,
            addr,
            conn: None,
            next_id: 0,
            stash: HashMap::new(),
            forgotten: HashSet::new(),
        };
        client.ensure_connected()?;
        Ok(client)
    }

    /// The settings this client was connected with.
    pub fn config(&self) -> &AirSimConfig {
        &self.cfg
    }

    /// Whether a connection is open (it may still have broken unnoticed).
    pub fn is_connected(&self) -> bool {
        self.conn.is_some()
    }

    fn ensure_connected(&mut self) -> Result<&mut Connection, RpcError> {
        if self.conn.is_none() {
            let mut wait = secs(self.cfg.backoff_s);
            let mut last = None;
            for attempt in 0..self.cfg.connect_attempts {
                if attempt > 0 {
                    std::thread::sleep(wait);
                    wait *= 2;
                }
                match TcpStream::connect_timeout(&self.addr, secs(self.cfg.connect_timeout_s)) {
                    Ok(s) => {
                        self.conn = Some(Connection::new(s, Limits::default()));
                        self.next_id = 0;
                        self.stash.clear();
                        self.forgotten.clear();
                        break;
                    }
                    Err(e) => last = Some(e),
                }
            }
            if self.conn.is_none() {
                let e = last.expect("at least one attempt");
                let reason = match e.kind() {
                    std::io::ErrorKind::ConnectionRefused => "connection refused".to_string(),
                    std::io::ErrorKind::TimedOut | std::io::ErrorKind::WouldBlock => {
                        format!("no answer within {} s", self.cfg.connect_timeout_s)
                    }
                    _ => e.to_string(),
                };
                return Err(RpcError::Io {
                    context: format!(
                        "no AirSim server at {} ({} attempts)",
                        self.addr, self.cfg.connect_attempts
                    ),
                    cause: std::io::Error::new(
                        e.kind(),
                        format!("{reason}; start one or run `skyfollow serve`"),
                    ),
                });
            }
        }
        Ok(self.conn.as_mut().expect("connected above"))
    }

    /// Sends a request without waiting for its answer (AirSim's `*Async`
    /// calls: the server answers a move when the motion ends).
    pub fn send(&mut self, method: &str, params: Vec<Value>) -> Result<Pending, RpcError> {
        let id = self.next_id;
        let msg = Message::Request {
            id,
            method: method.to_string(),
            params,
        };
        let conn = self.ensure_connected()?;
        if let Err(e) = conn.send(&msg) {
            self.conn = None;
            return Err(e);
        }
        self.next_id = if id >= MAX_ID { 0 } else { id + 1 };
        Ok(Pending {
            id,
            method: method.to_string(),
        })
    }

    /// Drops a pending call: its answer is discarded when it comes.
    pub fn forget(&mut self, pending: Pending) {
        if self.stash.remove(&pending.id).is_none() {
            self.forgotten.insert(pending.id);
        }
    }

    /// Waits for the answer to a pending call.
    pub fn wait(&mut self, pending: Pending) -> Result<Value, RpcError> {
        let timeout = secs(self.cfg.call_timeout_s);
        let outcome = loop {
            if let Some(answer) = self.stash.remove(&pending.id) {
                break Ok(answer);
            }
            let Some(conn) = self.conn.as_mut() else {
                break Err(RpcError::Closed(format!(
                    " before `{}` was answered",
                    pending.method
                )));
            };
            match conn.recv(Some(timeout)) {
                Ok(Some(Message::Response {
                    id: Some(id),
                    error,
                    result,
                })) => {
                    if id == pending.id {
                        break Ok((error, result));
                    } else if !self.forgotten.remove(&id) {
                        self.stash.insert(id, (error, result));
                    }
                }
                Ok(Some(Message::Response {
                    id: None, error, ..
                })) => {
                    break Err(RpcError::Remote {
                        method: pending.method.clone(),
                        message: format!(
                            "the server rejected the connection's data: {}",
                            text(&error)
                        ),
                    });
                }
                // A server has no business sending requests or notifies.
                Ok(Some(_)) => {}
                Ok(None) => {
                    break Err(RpcError::Timeout {
                        method: pending.method.clone(),
                        after: timeout,
                    })
                }
                Err(e) => break Err(e),
            }
        };
        match outcome {
            Ok((Value::Nil, result)) => Ok(result),
            Ok((error, _)) => Err(RpcError::Remote {
                method: pending.method,
                message: text(&error),
            }),
            Err(e) => {
                if e.is_fatal() {
                    // A late answer after a timeout, or a broken stream:
                    // start afresh on the next call.
                    if let Some(c) = self.conn.take() {
                        c.shutdown();
                    }
                }
                Err(e)
            }
        }
    }

    /// Calls `method` and returns its raw result.
    pub fn call(&mut self, method: &str, params: Vec<Value>) -> Result<Value, RpcError> {
        let p = self.send(method, params)?;
        self.wait(p)
    }

    /// Calls `method` and converts the result.
    pub fn call_as<T: DeserializeOwned>(
        &mut self,
        method: &str,
        params: Vec<Value>,
    ) -> Result<T, RpcError> {
        let v = self.call(method, params)?;
        from_value(v).map_err(|detail| RpcError::BadResult {
            method: method.into(),
            detail,
        })
    }

    fn vn(&self) -> Value {
        Value::from(self.cfg.vehicle_name.as_str())
    }

    fn unit(&mut self, method: &str, params: Vec<Value>) -> Result<(), RpcError> {
        self.call(method, params).map(|_| ())
    }

    // ---- connection and control ----

    /// `ping`: true when the server is alive and answering.
    pub fn ping(&mut self) -> Result<bool, RpcError> {
        self.call_as("ping", vec![])
    }
    /// `getServerVersion`: the server's RPC protocol version.
    pub fn get_server_version(&mut self) -> Result<i64, RpcError> {
        self.call_as("getServerVersion", vec![])
    }
    /// `getMinRequiredClientVersion`: the oldest client version the server
    /// accepts ([`confirm_connection`](Self::confirm_connection) compares it to
    /// [`CLIENT_VERSION`]).
    pub fn get_min_required_client_version(&mut self) -> Result<i64, RpcError> {
        self.call_as("getMinRequiredClientVersion", vec![])
    }
    /// `confirmConnection`: ping, then check both sides' versions.
    pub fn confirm_connection(&mut self) -> Result<i64, RpcError> {
        if !self.ping()? {
            return Err(RpcError::BadResult {
                method: "ping".into(),
                detail: "returned false".into(),
            });
        }
        let server = self.get_server_version()?;
        let min_client = self.get_min_required_client_version()?;
        if min_client > CLIENT_VERSION {
            return Err(RpcError::BadResult {
                method: "getMinRequiredClientVersion".into(),
                detail: format!(
                    "the server needs client version {min_client}, this client is {CLIENT_VERSION}"
                ),
            });
        }
        Ok(server)
    }
    /// `reset`: puts the vehicle back at its start and clears the collision
    /// flag (a real AirSim's start is the level's; no seed).
    pub fn reset(&mut self) -> Result<(), RpcError> {
        self.unit("reset", vec![])
    }
    /// `enableApiControl`: lets (or stops) this client fly the vehicle;
    /// AirSim ignores move commands without it.
    pub fn enable_api_control(&mut self, enabled: bool) -> Result<(), RpcError> {
        let vn = self.vn();
        self.unit("enableApiControl", vec![enabled.into(), vn])
    }
    /// `isApiControlEnabled`: whether API control is on for the vehicle.
    pub fn is_api_control_enabled(&mut self) -> Result<bool, RpcError> {
        let vn = self.vn();
        self.call_as("isApiControlEnabled", vec![vn])
    }
    /// `armDisarm`: arms (true) or disarms the motors; true on success.
    pub fn arm_disarm(&mut self, arm: bool) -> Result<bool, RpcError> {
        let vn = self.vn();
        self.call_as("armDisarm", vec![arm.into(), vn])
    }

    // ---- simulation clock ----

    /// `simPause`: freezes (true) or releases the simulation clock; the
    /// lock-step backend keeps it frozen between steps.
    pub fn sim_pause(&mut self, paused: bool) -> Result<(), RpcError> {
        self.unit("simPause", vec![paused.into()])
    }
    /// Python's `simIsPause()`, which sends `simIsPaused`.
    pub fn sim_is_paused(&mut self) -> Result<bool, RpcError> {
        self.call_as("simIsPaused", vec![])
    }
    /// `simContinueForTime`: runs a paused simulation for `seconds` of
    /// simulated time, then pauses it again.
    pub fn sim_continue_for_time(&mut self, seconds: f64) -> Result<(), RpcError> {
        self.unit("simContinueForTime", vec![seconds.into()])
    }
    /// `simContinueForFrames`: runs a paused simulation for `frames`
    /// rendered frames, then pauses it again.
    pub fn sim_continue_for_frames(&mut self, frames: u32) -> Result<(), RpcError> {
        self.unit("simContinueForFrames", vec![frames.into()])
    }

    // ---- flight (each blocks until the motion ends; see `send` to overlap) ----

    /// `takeoff`: climbs to the server's takeoff altitude, waiting at most
    /// `timeout_s`; true when it got there.
    pub fn takeoff(&mut self, timeout_s: f64) -> Result<bool, RpcError> {
        let vn = self.vn();
        self.call_as("takeoff", vec![timeout_s.into(), vn])
    }
    /// `land`: descends until landed, waiting at most `timeout_s`; true
    /// when it landed.
    pub fn land(&mut self, timeout_s: f64) -> Result<bool, RpcError> {
        let vn = self.vn();
        self.call_as("land", vec![timeout_s.into(), vn])
    }
    /// The parameters of the velocity moves, in wire order.
    pub fn velocity_params(
        &self,
        v: [f64; 3],
        duration: f64,
        drivetrain: i32,
        yaw_mode: YawMode,
    ) -> Vec<Value> {
        vec![
            v[0].into(),
            v[1].into(),
            v[2].into(),
            duration.into(),
            drivetrain.into(),
            to_value(&yaw_mode),
            self.vn(),
        ]
    }
    /// One of the velocity moves (`moveByVelocity`, `moveByVelocityBodyFrame`,
    /// `moveByVelocityZ`); see [`VelocityMove`] for what `v` means.
    pub fn move_by(
        &mut self,
        kind: VelocityMove,
        v: [f64; 3],
        duration: f64,
        drivetrain: i32,
        yaw_mode: YawMode,
    ) -> Result<bool, RpcError> {
        let p = self.velocity_params(v, duration, drivetrain, yaw_mode);
        self.call_as(kind.method(), p)
    }
    /// Yaw rate in deg/s.
    pub fn rotate_by_yaw_rate(
        &mut self,
        yaw_rate_deg: f64,
        duration: f64,
    ) -> Result<bool, RpcError> {
        let vn = self.vn();
        self.call_as(
            "rotateByYawRate",
            vec![yaw_rate_deg.into(), duration.into(), vn],
        )
    }
    /// `hover`: stops and holds the current position.
    pub fn hover(&mut self) -> Result<bool, RpcError> {
        let vn = self.vn();
        self.call_as("hover", vec![vn])
    }

    // ---- images and state ----

    /// `simGetImages`: one [`ImageResponse`] per request, in order, from the
    /// vehicle's cameras.
    pub fn sim_get_images(
        &mut self,
        requests: &[ImageRequest],
    ) -> Result<Vec<ImageResponse>, RpcError> {
        let vn = self.vn();
        self.call_as("simGetImages", vec![to_value(requests), vn, false.into()])
    }
    /// One image as PNG bytes.
    pub fn sim_get_image(&mut self, camera: &str, image_type: i32) -> Result<Vec<u8>, RpcError> {
        let vn = self.vn();
        let v = self.call(
            "simGetImage",
            vec![camera.into(), image_type.into(), vn, false.into()],
        )?;
        match v {
            Value::Binary(b) => Ok(b),
            Value::String(s) => Ok(s.into_bytes()),
            other => Err(RpcError::BadResult {
                method: "simGetImage".into(),
                detail: format!("expected bytes, got {}", crate::rpc::kind(&other)),
            }),
        }
    }
    /// `simGetCollisionInfo`: the latest collision since the last `reset`.
    pub fn sim_get_collision_info(&mut self) -> Result<CollisionInfo, RpcError> {
        let vn = self.vn();
        self.call_as("simGetCollisionInfo", vec![vn])
    }
    /// `getMultirotorState`: kinematics, collision, landed state and GPS of
    /// the vehicle.
    pub fn get_multirotor_state(&mut self) -> Result<MultirotorState, RpcError> {
        let vn = self.vn();
        self.call_as("getMultirotorState", vec![vn])
    }
    /// `simGetCameraInfo`: the named camera's pose and horizontal FOV.
    pub fn sim_get_camera_info(&mut self, camera: &str) -> Result<CameraInfo, RpcError> {
        let vn = self.vn();
        self.call_as("simGetCameraInfo", vec![camera.into(), vn, false.into()])
    }

    // ---- poses and scene ----

    /// Relative to the vehicle's start point.
    pub fn sim_get_vehicle_pose(&mut self) -> Result<Pose, RpcError> {
        let vn = self.vn();
        self.call_as("simGetVehiclePose", vec![vn])
    }
    /// `simSetVehiclePose`: teleports the vehicle (pose relative to its
    /// start point, as [`sim_get_vehicle_pose`](Self::sim_get_vehicle_pose)
    /// reports it); `ignore_collision` lets it land inside geometry.
    pub fn sim_set_vehicle_pose(
        &mut self,
        pose: Pose,
        ignore_collision: bool,
    ) -> Result<(), RpcError> {
        let vn = self.vn();
        self.unit(
            "simSetVehiclePose",
            vec![to_value(&pose), ignore_collision.into(), vn],
        )
    }
    /// World frame; all NaN when no such object exists.
    pub fn sim_get_object_pose(&mut self, name: &str) -> Result<Pose, RpcError> {
        self.call_as("simGetObjectPose", vec![name.into()])
    }
    /// `simSetObjectPose`: moves a scene object to a world-frame pose; true
    /// when it moved (`skyfollow serve` answers false: its person walks its
    /// route).
    pub fn sim_set_object_pose(
        &mut self,
        name: &str,
        pose: Pose,
        teleport: bool,
    ) -> Result<bool, RpcError> {
        self.call_as(
            "simSetObjectPose",
            vec![name.into(), to_value(&pose), teleport.into()],
        )
    }
    /// `simListSceneObjects`: the names of the scene objects matching the
    /// regular expression `name_regex`.
    pub fn sim_list_scene_objects(&mut self, name_regex: &str) -> Result<Vec<String>, RpcError> {
        self.call_as("simListSceneObjects", vec![name_regex.into()])
    }
    /// `simSetSegmentationObjectID`: gives the mesh (or every mesh matching
    /// the regex, with `is_name_regex`) the segmentation id `object_id`;
    /// true on success.
    pub fn sim_set_segmentation_object_id(
        &mut self,
        mesh_name: &str,
        object_id: i32,
        is_name_regex: bool,
    ) -> Result<bool, RpcError> {
        self.call_as(
            "simSetSegmentationObjectID",
            vec![mesh_name.into(), object_id.into(), is_name_regex.into()],
        )
    }

    // ---- detections ----

    /// A detection call's parameters: `camera, image_type`, then `extra`,
    /// then the vehicle name and `external = false`.
    fn detection_params(&self, camera: &str, image_type: i32, extra: Option<Value>) -> Vec<Value> {
        let mut p = vec![camera.into(), image_type.into()];
        p.extend(extra);
        p.extend([self.vn(), false.into()]);
        p
    }
    /// `simSetDetectionFilterRadius`: how far (centimetres) the camera's
    /// detector looks for the meshes named by the filter.
    pub fn sim_set_detection_filter_radius(
        &mut self,
        camera: &str,
        image_type: i32,
        radius_cm: f64,
    ) -> Result<(), RpcError> {
        let p = self.detection_params(camera, image_type, Some(radius_cm.into()));
        self.unit("simSetDetectionFilterRadius", p)
    }
    /// `simAddDetectionFilterMeshName`: adds a mesh-name wildcard to the
    /// camera's detection filter (`simGetDetections` reports matching meshes).
    pub fn sim_add_detection_filter_mesh_name(
        &mut self,
        camera: &str,
        image_type: i32,
        mesh_name: &str,
    ) -> Result<(), RpcError> {
        let p = self.detection_params(camera, image_type, Some(mesh_name.into()));
        self.unit("simAddDetectionFilterMeshName", p)
    }
    /// `simClearDetectionMeshNames`: empties the camera's detection filter.
    pub fn sim_clear_detection_mesh_names(
        &mut self,
        camera: &str,
        image_type: i32,
    ) -> Result<(), RpcError> {
        let p = self.detection_params(camera, image_type, None);
        self.unit("simClearDetectionMeshNames", p)
    }
    /// `simGetDetections`: the meshes the camera's detection filter currently
    /// sees, with their boxes.
    pub fn sim_get_detections(
        &mut self,
        camera: &str,
        image_type: i32,
    ) -> Result<Vec<DetectionInfo>, RpcError> {
        let p = self.detection_params(camera, image_type, None);
        self.call_as("simGetDetections", p)
    }

    // ---- other ----

    /// `simSetTimeOfDay` with the Python client's defaults for everything
    /// but `enabled` (no start date, clock speed 1, update every 60 s, move
    /// the sun).
    pub fn sim_set_time_of_day(&mut self, enabled: bool) -> Result<(), RpcError> {
        self.unit(
            "simSetTimeOfDay",
            vec![
                enabled.into(),
                "".into(),
                false.into(),
                1.into(),
                60.into(),
                true.into(),
            ],
        )
    }

    // ---- skyfollow extensions (answered by `skyfollow serve` only) ----

    /// `skyfollowVersion`: the skyfollow server's protocol version, or an
    /// RPC error from a real AirSim (which does not know the method).
    pub fn skyfollow_version(&mut self) -> Result<i64, RpcError> {
        self.call_as(crate::EXT_VERSION, vec![])
    }
    /// `skyfollowReset(seed)`: a new episode of the served world for `seed`
    /// (AirSim's `reset` has no seed).
    pub fn skyfollow_reset(&mut self, seed: u64) -> Result<(), RpcError> {
        self.unit(crate::EXT_RESET, vec![seed.into()])
    }
}

fn resolve(addr: &str) -> Result<SocketAddr, RpcError> {
    let bad = |why: String| RpcError::Io {
        context: format!("AirSim address {addr:?}"),
        cause: std::io::Error::new(std::io::ErrorKind::InvalidInput, why),
    };
    let mut addrs = addr
        .to_socket_addrs()
        .map_err(|e| bad(format!("expected HOST:PORT such as 127.0.0.1:41451 ({e})")))?;
    addrs
        .next()
        .ok_or_else(|| bad("resolves to no address".into()))
}

/// An RPC error value as text (AirSim sends strings).
fn text(v: &Value) -> String {
    match v.as_str() {
        Some(s) => s.to_string(),
        None => v.to_string(),
    }
}
