//! The client against a served embedded world on 127.0.0.1 (ephemeral port).

use super::*;
use crate::client::AirSimClient;
use crate::config::AirSimConfig;
use crate::types::*;
use skyfollow_sim::SimConfig;
use std::io::{Read, Write};

pub(crate) fn serve(world: &str, seed: u64) -> ServerHandle {
    let sim = EmbeddedSim::load(world, SimConfig::default()).expect("builtin world");
    Server::bind(sim, seed, "127.0.0.1:0")
        .expect("bind loopback")
        .spawn()
}

fn client(h: &ServerHandle) -> AirSimClient {
    let cfg = AirSimConfig {
        addr: h.local_addr().to_string(),
        call_timeout_s: 10.0,
        ..Default::default()
    };
    AirSimClient::connect(cfg).expect("connect")
}

/// A client with API control, armed, world paused.
fn controlled(h: &ServerHandle) -> AirSimClient {
    let mut c = client(h);
    assert_eq!(c.confirm_connection().unwrap(), SERVER_VERSION);
    c.sim_pause(true).unwrap();
    c.reset().unwrap();
    c.enable_api_control(true).unwrap();
    assert!(c.arm_disarm(true).unwrap());
    c
}

/// Holds a body-frame move for `dt` in lock-step.
fn step(c: &mut AirSimClient, forward: f64, vertical: f64, yaw_rate_deg: f64, dt: f64) {
    let yaw = YawMode {
        is_rate: true,
        yaw_or_rate: yaw_rate_deg,
    };
    let p = c.velocity_params(
        [forward, 0.0, vertical],
        dt,
        drivetrain::MAX_DEGREE_OF_FREEDOM,
        yaw,
    );
    let pending = c.send("moveByVelocityBodyFrame", p).unwrap();
    c.sim_continue_for_time(dt).unwrap();
    assert_eq!(c.wait(pending).unwrap(), Value::from(true));
}

#[test]
fn takeoff_move_images_collision_reset() {
    let h = serve("tiny", 3);
    let mut c = controlled(&h);
    let start = c.sim_get_vehicle_pose().unwrap();
    assert!(
        start.position.to_glam().length() < 1e-6,
        "vehicle poses are relative to the start: {start:?}"
    );
    assert_eq!(
        c.get_multirotor_state().unwrap().landed_state,
        landed_state::LANDED
    );

    assert!(c.takeoff(20.0).unwrap());
    let up = c.sim_get_vehicle_pose().unwrap();
    assert!(
        up.position.z_val < -1.0,
        "takeoff climbs (NED z goes negative): {up:?}"
    );
    assert_eq!(
        c.get_multirotor_state().unwrap().landed_state,
        landed_state::FLYING
    );

    // One second forward at 1 m/s in the body frame: along the heading.
    let before = c.sim_get_vehicle_pose().unwrap().to_sim();
    step(&mut c, 1.0, 0.0, 0.0, 1.0);
    let after = c.sim_get_vehicle_pose().unwrap().to_sim();
    let moved = after.position - before.position;
    let along = moved.dot(before.forward());
    assert!(
        along > 0.6 && along < 1.05,
        "moved {along} m along the heading"
    );
    assert!(
        (moved - before.forward() * along).length() < 0.05,
        "sideways drift {moved}"
    );

    // Images: depth floats, BGR scene bytes, palette segmentation, PNG.
    let reqs = [
        ImageRequest {
            camera_name: "0".into(),
            image_type: image_type::DEPTH_PERSPECTIVE,
            pixels_as_float: true,
            compress: false,
        },
        ImageRequest {
            camera_name: "0".into(),
            image_type: image_type::SCENE,
            pixels_as_float: false,
            compress: false,
        },
        ImageRequest {
            camera_name: "front_center".into(),
            image_type: image_type::SEGMENTATION,
            pixels_as_float: false,
            compress: false,
        },
        ImageRequest {
            camera_name: "0".into(),
            image_type: image_type::SCENE,
            pixels_as_float: false,
            compress: true,
        },
    ];
    let r = c.sim_get_images(&reqs).unwrap();
    assert_eq!(r.len(), 4);
    let (w, hgt) = (r[0].width as usize, r[0].height as usize);
    assert_eq!((w, hgt), (84, 84));
    assert_eq!(r[0].image_data_float.len(), w * hgt);
    assert!(r[0]
        .image_data_float
        .iter()
        .all(|d| d.is_finite() && *d > 0.0 && *d <= 100.0));
    assert_eq!(r[1].image_data_uint8.len(), w * hgt * 3);
    assert!(r[2]
        .image_data_uint8
        .chunks(3)
        .all(|p| crate::palette::id_of([p[0], p[1], p[2]]) != 0 || p == [0, 0, 0]));
    let png = image::load_from_memory(&r[3].image_data_uint8)
        .unwrap()
        .to_rgb8();
    assert_eq!(png.dimensions(), (84, 84));
    // PNG is RGB, the raw bytes BGR: the same picture.
    let raw = &r[1].image_data_uint8;
    assert_eq!([raw[2], raw[1], raw[0]], png.get_pixel(0, 0).0);
    assert!(r[0].time_stamp > 0 && r[0].time_stamp == r[1].time_stamp);

    // Turn to face a side wall (the corridor is 3 m wide) and fly into it.
    assert!(!c.sim_get_collision_info().unwrap().has_collided);
    step(&mut c, 0.0, 0.0, 90.0, 1.0);
    step(&mut c, 0.0, 0.0, 0.0, 0.5);
    step(&mut c, 2.0, 0.0, 0.0, 3.0);
    let hit = c.sim_get_collision_info().unwrap();
    assert!(hit.has_collided, "{hit:?}");
    assert!(hit.time_stamp > r[0].time_stamp);
    assert!(!hit.object_name.is_empty());
    assert!(c.get_multirotor_state().unwrap().collision.has_collided);

    // Reset: back at the start, on the ground, no collision, control lost.
    c.reset().unwrap();
    let back = c.sim_get_vehicle_pose().unwrap();
    assert!(back.position.to_glam().length() < 1e-6, "{back:?}");
    assert!(!c.sim_get_collision_info().unwrap().has_collided);
    assert!(!c.is_api_control_enabled().unwrap());
    let err = c.takeoff(20.0).unwrap_err().to_string();
    assert!(err.contains("enableApiControl"), "{err}");
}

#[test]
fn pause_freezes_the_world_and_continue_advances_it_exactly() {
    let h = serve("tiny", 1);
    let mut c = controlled(&h);
    let person = |c: &mut AirSimClient| {
        c.sim_get_object_pose(PERSON_NAME)
            .unwrap()
            .position
            .to_glam()
    };
    assert!(c.sim_is_paused().unwrap());
    let p0 = person(&mut c);
    let t0 = c.get_multirotor_state().unwrap().timestamp;
    std::thread::sleep(Duration::from_millis(150));
    assert_eq!(person(&mut c), p0, "paused: the person stands still");
    assert_eq!(c.get_multirotor_state().unwrap().timestamp, t0);
    c.sim_continue_for_time(0.5).unwrap();
    assert!(
        c.sim_is_paused().unwrap(),
        "paused again after simContinueForTime"
    );
    assert_eq!(
        c.get_multirotor_state().unwrap().timestamp - t0,
        500_000_000
    );
    assert_ne!(person(&mut c), p0, "the person walked");
    c.sim_continue_for_frames(10).unwrap();
    assert_eq!(
        c.get_multirotor_state().unwrap().timestamp - t0,
        600_000_000
    );
    // Unpaused, the world runs in real time.
    c.sim_pause(false).unwrap();
    let p1 = person(&mut c);
    let deadline = Instant::now() + Duration::from_secs(5);
    while person(&mut c) == p1 {
        assert!(
            Instant::now() < deadline,
            "the world does not run when unpaused"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn async_moves_are_answered_when_the_motion_ends() {
    let h = serve("tiny", 2);
    let mut c = controlled(&h);
    c.takeoff(20.0).unwrap();
    let yaw = YawMode::default();
    let p = c.velocity_params([0.5, 0.0, 0.0], 0.3, 0, yaw);
    let pending = c.send("moveByVelocityBodyFrame", p).unwrap();
    // Other calls are answered meanwhile; the move is not (paused).
    assert!(c.ping().unwrap());
    c.sim_continue_for_time(0.1).unwrap();
    assert!(c.ping().unwrap());
    c.sim_continue_for_time(0.2).unwrap();
    assert_eq!(c.wait(pending).unwrap(), Value::from(true));
    // A move replaced by another is answered then.
    let first = c
        .send(
            "rotateByYawRate",
            vec![10.0.into(), 100.0.into(), "".into()],
        )
        .unwrap();
    assert!(c.hover().unwrap());
    assert_eq!(c.wait(first).unwrap(), Value::from(true));
}

#[test]
fn scene_objects_poses_and_detections() {
    let h = serve("tiny", 4);
    let mut c = controlled(&h);
    c.takeoff(20.0).unwrap();
    let people = c.sim_list_scene_objects("Person.*").unwrap();
    assert_eq!(people, [PERSON_NAME]);
    assert!(c.sim_list_scene_objects(".*").unwrap().len() > 2);
    assert!(c
        .sim_get_object_pose("NoSuchThing")
        .unwrap()
        .position
        .x_val
        .is_nan());
    // No filter, no detections; with a matching filter, the person's box.
    assert!(c
        .sim_get_detections("0", image_type::SCENE)
        .unwrap()
        .is_empty());
    c.sim_add_detection_filter_mesh_name("0", image_type::SCENE, "person*")
        .unwrap();
    c.sim_set_detection_filter_radius("0", image_type::SCENE, 20_000.0)
        .unwrap();
    let d = c.sim_get_detections("0", image_type::SCENE).unwrap();
    assert_eq!(d.len(), 1, "{d:?}");
    assert_eq!(d[0].name, PERSON_NAME);
    let b = d[0].box2d;
    assert!(b.min.x_val < b.max.x_val && b.min.y_val < b.max.y_val && b.max.x_val <= 84.0);
    assert!(
        d[0].relative_pose.position.x_val > 1.0,
        "the person is ahead of the camera"
    );
    // Too small a radius (the person is ~3 m away) filters it out.
    c.sim_set_detection_filter_radius("0", image_type::SCENE, 50.0)
        .unwrap();
    assert!(c
        .sim_get_detections("0", image_type::SCENE)
        .unwrap()
        .is_empty());
    c.sim_clear_detection_mesh_names("0", image_type::SCENE)
        .unwrap();
    assert!(c
        .sim_get_detections("0", image_type::SCENE)
        .unwrap()
        .is_empty());
}

#[test]
fn set_vehicle_pose_keeps_nan_components() {
    let h = serve("tiny", 5);
    let mut c = controlled(&h);
    c.takeoff(20.0).unwrap();
    let before = c.sim_get_vehicle_pose().unwrap();
    let target = Pose {
        position: Vector3r::new(1.0, f32::NAN, f32::NAN),
        orientation: Quaternionr::nan(),
    };
    c.sim_set_vehicle_pose(target, true).unwrap();
    let after = c.sim_get_vehicle_pose().unwrap();
    assert!((after.position.x_val - 1.0).abs() < 1e-5);
    assert!((after.position.z_val - before.position.z_val).abs() < 1e-5);
    assert!((after.position.y_val - before.position.y_val).abs() < 1e-5);
}

#[test]
fn bad_calls_get_rpc_errors_that_say_what_is_wrong() {
    let h = serve("tiny", 6);
    let mut c = controlled(&h);
    let e = c.call("simFlyToTheMoon", vec![]).unwrap_err().to_string();
    assert!(e.contains("unknown method \"simFlyToTheMoon\""), "{e}");
    let e = c
        .call("simPause", vec!["yes".into()])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("argument 1 (is_paused) must be a bool, got a string"),
        "{e}"
    );
    let e = c
        .call("simContinueForTime", vec![(-1.0).into()])
        .unwrap_err()
        .to_string();
    assert!(e.contains(">= 0 seconds"), "{e}");
    let e = c
        .call(
            "moveByVelocityBodyFrame",
            vec![1.0.into(), 1.0.into(), 0.into(), 1.into()],
        )
        .unwrap_err()
        .to_string();
    assert!(e.contains("cannot fly sideways"), "{e}");
    let e = c
        .call("simGetImages", vec![Value::from(3)])
        .unwrap_err()
        .to_string();
    assert!(e.contains("argument 1 (requests)"), "{e}");
    let bad_type = ImageRequest {
        camera_name: "0".into(),
        image_type: 7,
        ..Default::default()
    };
    let e = c.sim_get_images(&[bad_type]).unwrap_err().to_string();
    assert!(e.contains("image type 7 is not rendered"), "{e}");
    let e = c.sim_get_image("back_center", 0).unwrap_err().to_string();
    assert!(e.contains("no camera named \"back_center\""), "{e}");
    let e = c
        .call("enableApiControl", vec![true.into(), "Drone7".into()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("no vehicle named \"Drone7\""), "{e}");
    let e = c.sim_continue_for_time(1e9).unwrap_err().to_string();
    assert!(e.contains("more than one call may advance"), "{e}");
    let many = vec![
        ImageRequest {
            camera_name: "0".into(),
            ..Default::default()
        };
        1000
    ];
    let e = c.sim_get_images(&many).unwrap_err().to_string();
    assert!(e.contains("1000 requests in one call"), "{e}");
    // The connection is still good.
    assert!(c.ping().unwrap());
}

/// A raw peer: bytes out, messages in (one decoder for the whole stream).
struct Raw {
    stream: TcpStream,
    decoder: crate::rpc::Decoder,
}

fn raw(h: &ServerHandle) -> Raw {
    let stream = TcpStream::connect(h.local_addr()).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(5)))
        .unwrap();
    Raw {
        stream,
        decoder: crate::rpc::Decoder::new(Limits::default()),
    }
}

impl Raw {
    fn write_all(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        self.stream.write_all(bytes)
    }
}

/// Reads one message; `None` once the server has closed the stream.
fn read_one(s: &mut Raw) -> Option<Message> {
    let mut buf = [0u8; 4096];
    loop {
        if let Some(m) = s.decoder.next_message().unwrap() {
            return Some(m);
        }
        match s.stream.read(&mut buf) {
            Ok(0) | Err(_) => return None,
            Ok(n) => s.decoder.feed(&buf[..n]),
        }
    }
}

#[test]
fn malformed_frames_and_absurd_lengths_get_errors_and_others_are_still_served() {
    let h = serve("tiny", 7);
    let mut good = client(&h);
    assert!(good.ping().unwrap());

    // Valid msgpack, not a request: an error with the id, and the stream goes on.
    let mut s = raw(&h);
    let mut bytes = Vec::new();
    rmpv::encode::write_value(
        &mut bytes,
        &Value::Array(vec![0.into(), 9.into(), 42.into(), Value::Array(vec![])]),
    )
    .unwrap();
    Message::Request {
        id: 10,
        method: "ping".into(),
        params: vec![],
    }
    .encode(&mut bytes);
    s.write_all(&bytes).unwrap();
    match read_one(&mut s) {
        Some(Message::Response {
            id: Some(9), error, ..
        }) => {
            assert!(
                error
                    .as_str()
                    .unwrap()
                    .contains("method name must be a string"),
                "{error}"
            )
        }
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        read_one(&mut s),
        Some(Message::Response {
            id: Some(10),
            error: Value::Nil,
            ..
        })
    ));

    // Broken msgpack: an error without an id, then the server hangs up.
    let mut s = raw(&h);
    s.write_all(&[0x94, 0x00, 0x01, 0xc1]).unwrap();
    match read_one(&mut s) {
        Some(Message::Response {
            id: None, error, ..
        }) => assert!(error.as_str().unwrap().contains("0xc1"), "{error}"),
        other => panic!("{other:?}"),
    }
    assert!(read_one(&mut s).is_none(), "closed after a broken stream");

    // An absurd length: rejected at once, not awaited.
    let mut s = raw(&h);
    s.write_all(&[
        0x94, 0x00, 0x02, 0xa1, b'm', 0x91, 0xc6, 0xff, 0xff, 0xff, 0xff,
    ])
    .unwrap();
    match read_one(&mut s) {
        Some(Message::Response {
            id: None, error, ..
        }) => {
            assert!(
                error.as_str().unwrap().contains("exceeds the limit"),
                "{error}"
            )
        }
        other => panic!("{other:?}"),
    }

    // The first client never noticed.
    assert!(good.ping().unwrap());
    assert_eq!(
        good.sim_list_scene_objects("Person_1").unwrap(),
        [PERSON_NAME]
    );
}

/// The error's text of connecting with `cfg`, which must fail.
fn connect_error(cfg: AirSimConfig) -> String {
    match AirSimClient::connect(cfg) {
        Ok(_) => panic!("connected"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn nothing_listening_is_a_clear_error() {
    // Bind and drop to find a port with nothing on it.
    let port = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let cfg = AirSimConfig {
        addr: format!("127.0.0.1:{port}"),
        connect_attempts: 2,
        backoff_s: 0.01,
        ..Default::default()
    };
    let e = connect_error(cfg);
    assert!(
        e.contains(&format!("no AirSim server at 127.0.0.1:{port}")),
        "{e}"
    );
    assert!(
        e.contains("connection refused; start one or run `skyfollow serve`"),
        "{e}"
    );
    let e = connect_error(AirSimConfig {
        addr: "nonsense".into(),
        ..Default::default()
    });
    assert!(e.contains("expected HOST:PORT"), "{e}");
}

#[test]
fn the_client_reconnects_after_the_server_restarts() {
    let h = serve("tiny", 8);
    let addr = h.local_addr();
    let mut c = client(&h);
    assert!(c.ping().unwrap());
    h.stop();
    assert!(c.ping().is_err(), "the server is gone");
    // Same port again (it was ours a moment ago).
    let sim = EmbeddedSim::load("tiny", SimConfig::default()).unwrap();
    let _h2 = Server::bind(sim, 8, &addr.to_string()).unwrap().spawn();
    assert!(c.ping().unwrap(), "reconnected with back-off");
}

/// A loopback proxy that keeps a copy of the bytes each way.
struct Recorder {
    addr: SocketAddr,
    to_server: Arc<Mutex<Vec<u8>>>,
    to_client: Arc<Mutex<Vec<u8>>>,
}

fn record(h: &ServerHandle) -> Recorder {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    let server = h.local_addr();
    let (to_server, to_client) = (
        Arc::new(Mutex::new(Vec::new())),
        Arc::new(Mutex::new(Vec::new())),
    );
    let (up, down) = (to_server.clone(), to_client.clone());
    std::thread::spawn(move || {
        let Ok((client, _)) = listener.accept() else {
            return;
        };
        let server = TcpStream::connect(server).unwrap();
        let pipe = |mut from: TcpStream, mut to: TcpStream, log: Arc<Mutex<Vec<u8>>>| {
            std::thread::spawn(move || {
                let mut buf = [0u8; 65536];
                while let Ok(n) = from.read(&mut buf) {
                    if n == 0 || to.write_all(&buf[..n]).is_err() {
                        break;
                    }
                    log.lock().unwrap().extend_from_slice(&buf[..n]);
                }
                let _ = to.shutdown(std::net::Shutdown::Both);
            })
        };
        pipe(client.try_clone().unwrap(), server.try_clone().unwrap(), up);
        pipe(server, client, down);
    });
    Recorder {
        addr,
        to_server,
        to_client,
    }
}

/// Refreshes the RPC fuzz targets' seeds (fuzz/corpus/rpc_server and
/// rpc_client) with real traffic: each scenario's requests as the client
/// sends them and the answers as the server sends them, on a 16x12 camera
/// (the size the fuzz targets use). Run by hand:
/// `cargo test -p skyfollow-airsim capture_fuzz_seeds -- --ignored`.
#[test]
#[ignore = "writes fuzz/corpus/; run by hand to refresh the seeds"]
fn capture_fuzz_seeds() {
    type Scenario = fn(&mut AirSimClient);
    let scenarios: [(&str, Scenario); 5] = [
        ("connect", |c| {
            c.confirm_connection().unwrap();
            c.sim_pause(true).unwrap();
            c.reset().unwrap();
            c.enable_api_control(true).unwrap();
            c.arm_disarm(true).unwrap();
            c.is_api_control_enabled().unwrap();
            c.sim_is_paused().unwrap();
            c.skyfollow_version().unwrap();
            c.skyfollow_reset(3).unwrap();
        }),
        ("flight", |c| {
            c.sim_pause(true).unwrap();
            c.enable_api_control(true).unwrap();
            c.takeoff(20.0).unwrap();
            step(c, 1.0, 0.0, 10.0, 0.5);
            let yaw = YawMode::default();
            let p = c.send(
                "moveByVelocityZ",
                c.velocity_params([0.5, 0.0, -1.5], 0.2, drivetrain::FORWARD_ONLY, yaw),
            );
            c.sim_continue_for_frames(20).unwrap();
            c.wait(p.unwrap()).unwrap();
            let p = c.send("hover", vec![Value::from("")]).unwrap();
            c.wait(p).unwrap();
            let p = c
                .send("land", vec![Value::from(60.0), Value::from("")])
                .unwrap();
            c.sim_continue_for_time(3.0).unwrap();
            c.wait(p).unwrap();
        }),
        ("images", |c| {
            let req = |t, float| ImageRequest {
                camera_name: "0".into(),
                image_type: t,
                pixels_as_float: float,
                compress: false,
            };
            c.sim_get_images(&[
                req(image_type::DEPTH_PERSPECTIVE, true),
                req(image_type::SCENE, false),
                req(image_type::SEGMENTATION, false),
            ])
            .unwrap();
            c.sim_get_image("0", image_type::SCENE).unwrap();
            c.sim_get_camera_info("0").unwrap();
        }),
        ("state", |c| {
            c.enable_api_control(true).unwrap();
            c.takeoff(20.0).unwrap();
            c.get_multirotor_state().unwrap();
            c.sim_get_collision_info().unwrap();
            let pose = c.sim_get_vehicle_pose().unwrap();
            c.sim_set_vehicle_pose(pose, true).unwrap();
            c.sim_list_scene_objects(".*").unwrap();
            c.sim_get_object_pose(PERSON_NAME).unwrap();
            c.sim_set_object_pose(PERSON_NAME, pose, true).unwrap();
            c.sim_set_segmentation_object_id("wall", 5, false).unwrap();
            c.sim_set_time_of_day(false).unwrap();
        }),
        ("detections", |c| {
            c.takeoff(20.0).unwrap();
            c.sim_add_detection_filter_mesh_name("0", image_type::SCENE, "Person*")
                .unwrap();
            c.sim_set_detection_filter_radius("0", image_type::SCENE, 20_000.0)
                .unwrap();
            c.sim_get_detections("0", image_type::SCENE).unwrap();
            c.sim_clear_detection_mesh_names("0", image_type::SCENE)
                .unwrap();
            // An error answer, for the client's error path.
            assert!(c.call("noSuchMethod", vec![]).is_err());
        }),
    ];
    let corpus = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/corpus");
    for (name, run) in scenarios {
        let config = SimConfig {
            width: 16,
            height: 12,
            ..SimConfig::default()
        };
        let sim = EmbeddedSim::load("tiny", config).unwrap();
        let h = Server::bind(sim, 1, "127.0.0.1:0").unwrap().spawn();
        let rec = record(&h);
        let mut c = AirSimClient::connect(AirSimConfig {
            addr: rec.addr.to_string(),
            ..Default::default()
        })
        .unwrap();
        run(&mut c);
        drop(c);
        std::thread::sleep(Duration::from_millis(200));
        // The targets' first byte is the read size less one: 64-byte reads.
        for (dir, bytes) in [
            ("rpc_server", &rec.to_server),
            ("rpc_client", &rec.to_client),
        ] {
            let mut seed = vec![63u8];
            seed.extend_from_slice(&bytes.lock().unwrap());
            std::fs::create_dir_all(corpus.join(dir)).unwrap();
            std::fs::write(corpus.join(dir).join(name), seed).unwrap();
        }
    }
}

#[test]
fn a_session_answers_bytes_as_the_socket_server_does() {
    let sim = EmbeddedSim::load("tiny", SimConfig::default()).unwrap();
    let mut s = Session::new(sim, 1).unwrap();
    let request = |id, method: &str, params| {
        let mut out = Vec::new();
        Message::Request {
            id,
            method: method.into(),
            params,
        }
        .encode(&mut out);
        out
    };
    let mut bytes = request(1, "ping", vec![]);
    bytes.extend(request(2, "simContinueForTime", vec![Value::from(1e9)]));
    bytes.extend(request(3, "isApiControlEnabled", vec![Value::from("")]));
    // Split mid-message: the answers come once each message is whole.
    let (a, b) = bytes.split_at(5);
    assert!(s.feed(a).is_empty());
    let out = s.feed(b);
    let mut d = crate::rpc::Decoder::new(Limits::default());
    d.feed(&out);
    let mut answers = Vec::new();
    while let Some(Message::Response { id, error, result }) = d.next_message().unwrap() {
        answers.push((id, error, result));
    }
    assert_eq!(answers.len(), 3, "{answers:?}");
    assert_eq!(answers[0], (Some(1), Value::Nil, Value::from(true)));
    assert!(
        answers[1]
            .1
            .as_str()
            .unwrap()
            .contains("call it repeatedly"),
        "{answers:?}"
    );
    assert_eq!(answers[2], (Some(3), Value::Nil, Value::from(false)));
    // A broken stream: one error without an id, then nothing more.
    let out = s.feed(&[0xc1, 0x90]);
    d.feed(&out);
    match d.next_message().unwrap() {
        Some(Message::Response {
            id: None, error, ..
        }) => {
            assert!(error.as_str().unwrap().contains("0xc1"), "{error}")
        }
        other => panic!("{other:?}"),
    }
    assert!(s.is_closed());
    assert!(s.feed(&request(4, "ping", vec![])).is_empty());
}
