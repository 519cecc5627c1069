//! The AirSim client and backend against servers that misbehave: one that
//! stalls, one that trickles a message that never ends, one that closes in
//! the middle of an answer, one that answers with the wrong types, one that
//! sends garbage, and a proxy in front of `skyfollow serve` that lies about
//! one method. Each call must fail with an error that says what happened
//! within the configured timeout, never hang (issue 18).
//!
//! Every fake server listens on 127.0.0.1 only and stops by itself within
//! a few seconds.

use rmpv::Value;
use skyfollow_airsim::rpc::{Decoder, Limits, Message};
use skyfollow_airsim::{AirSimClient, AirSimConfig, AirSimSim, Server};
use skyfollow_sim::{EmbeddedSim, ImageType, SimConfig};
use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::time::{Duration, Instant};

/// The call timeout every test configures.
const TIMEOUT: f64 = 0.5;
/// How long a fake server keeps any connection at most.
const SERVER_LIFE: Duration = Duration::from_secs(4);

/// Reads one request from `s` (waiting at most the server's life).
fn read_request(s: &mut TcpStream, d: &mut Decoder) -> Option<(u32, String)> {
    s.set_read_timeout(Some(SERVER_LIFE)).unwrap();
    let mut buf = [0u8; 4096];
    loop {
        match d.next_message() {
            Ok(Some(Message::Request { id, method, .. })) => return Some((id, method)),
            Ok(Some(_)) => continue,
            Ok(None) => {}
            Err(_) => return None,
        }
        match s.read(&mut buf) {
            Ok(0) | Err(_) => return None,
            Ok(n) => d.feed(&buf[..n]),
        }
    }
}

fn response(id: u32, result: Value) -> Vec<u8> {
    let mut out = Vec::new();
    Message::Response {
        id: Some(id),
        error: Value::Nil,
        result,
    }
    .encode(&mut out);
    out
}

/// A one-connection fake server running `serve` on the accepted stream.
fn fake(serve: impl FnOnce(TcpStream, Decoder) + Send + 'static) -> String {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap().to_string();
    std::thread::spawn(move || {
        if let Ok((s, _)) = listener.accept() {
            serve(s, Decoder::new(Limits::default()));
        }
    });
    addr
}

/// The config for `addr` that gives up fast: one attempt, [`TIMEOUT`].
fn quick(addr: &str) -> AirSimConfig {
    AirSimConfig {
        call_timeout_s: TIMEOUT,
        connect_attempts: 1,
        ..AirSimConfig::at(addr)
    }
}

fn client(addr: &str) -> AirSimClient {
    AirSimClient::connect(quick(addr)).unwrap()
}

/// Runs `call`, checks it failed within the timeout (plus slack for a
/// loaded machine) and returns the error's text.
fn fails_in_time<T: std::fmt::Debug, E: std::fmt::Display>(
    call: impl FnOnce() -> Result<T, E>,
) -> String {
    let start = Instant::now();
    let r = call();
    let took = start.elapsed();
    assert!(
        took < Duration::from_secs_f64(TIMEOUT + 1.5),
        "took {took:?} with a {TIMEOUT} s timeout"
    );
    match r {
        Ok(v) => panic!("succeeded: {v:?}"),
        Err(e) => e.to_string(),
    }
}

/// Checks that the error `e` names every one of `words`.
fn assert_names(e: &str, words: &[&str]) {
    assert!(words.iter().all(|w| e.contains(w)), "{e}");
}

/// A fake server that reads one request and hands its id to `answer`.
fn fake_answering(answer: impl FnOnce(TcpStream, u32) + Send + 'static) -> String {
    fake(move |mut s, mut d| {
        if let Some((id, _)) = read_request(&mut s, &mut d) {
            answer(s, id);
        }
    })
}

/// A fake server that reads one request, writes `bytes` and then stalls.
fn fake_stalling(bytes: &'static [u8]) -> String {
    fake(move |mut s, mut d| {
        let _ = read_request(&mut s, &mut d);
        let _ = s.write_all(bytes);
        std::thread::sleep(SERVER_LIFE);
    })
}

/// A fake server that answers every request with `result`.
fn fake_always(result: Value) -> String {
    fake(move |mut s, mut d| {
        while let Some((id, _)) = read_request(&mut s, &mut d) {
            if s.write_all(&response(id, result.clone())).is_err() {
                return;
            }
        }
    })
}

#[test]
fn a_server_that_never_answers_is_a_timeout_naming_the_call() {
    let addr = fake_stalling(&[]);
    let e = fails_in_time(|| client(&addr).ping());
    assert_names(&e, &["`ping` got no answer within 500ms"]);
}

#[test]
fn a_message_trickled_forever_still_times_out_at_the_deadline() {
    // A byte every 50 ms of an image that claims 1 MB: every read succeeds,
    // none completes the message.
    let addr = fake_answering(|mut s, id| {
        let mut head = vec![0x94, 0x01];
        rmp::encode::write_uint(&mut head, id as u64).unwrap();
        head.extend_from_slice(&[0xc0, 0xc6, 0x00, 0x10, 0x00, 0x00]);
        let _ = s.write_all(&head);
        let start = Instant::now();
        while start.elapsed() < SERVER_LIFE && s.write_all(&[0]).is_ok() {
            std::thread::sleep(Duration::from_millis(50));
        }
    });
    let e = fails_in_time(|| client(&addr).sim_get_image("0", 0));
    assert_names(&e, &["`simGetImage` got no answer within 500ms"]);
}

#[test]
fn a_server_closing_mid_answer_is_a_clear_error() {
    let addr = fake_answering(|mut s, id| {
        let full = response(id, Value::from("a long enough string result"));
        let _ = s.write_all(&full[..full.len() / 2]);
    });
    let e = fails_in_time(|| client(&addr).ping());
    assert_names(&e, &["closed the connection in the middle of a message"]);
}

#[test]
fn answers_of_the_wrong_type_name_the_call_and_the_type() {
    let addr = fake_always(Value::from("nonsense"));
    let mut c = client(&addr);
    let e = fails_in_time(|| c.ping());
    assert_names(&e, &["`ping`", "expected bool"]);
    let e = fails_in_time(|| c.get_multirotor_state());
    assert_names(&e, &["`getMultirotorState`", "expected MultirotorState"]);
    let e = fails_in_time(|| c.sim_get_images(&[]));
    assert_names(&e, &["`simGetImages`", "expected Vec<ImageResponse>,"]);
}

#[test]
fn garbage_from_the_server_is_a_malformed_stream() {
    let addr = fake_stalling(&[0xc1, 0xc1, 0xc1]);
    let e = fails_in_time(|| client(&addr).ping());
    assert_names(&e, &["malformed msgpack-RPC frame", "0xc1"]);
}

#[test]
fn the_backend_refuses_a_server_that_answers_nonsense_at_connect() {
    let addr = fake_always(Value::from(42));
    let cfg = quick(&addr);
    let e = fails_in_time(|| AirSimSim::connect(&cfg).map(|_| ()));
    assert_names(&e, &[addr.as_str(), "`ping`"]);
}

/// A proxy in front of a real server that passes everything through but
/// replaces the result of `method`'s answers with `lie`.
fn lying_proxy(server: String, method: &'static str, lie: Value) -> String {
    fake(move |client, mut from_client| {
        let mut server = TcpStream::connect(server).unwrap();
        let (mut c_in, mut s_out) = (client.try_clone().unwrap(), server.try_clone().unwrap());
        let ids = std::sync::Arc::new(std::sync::Mutex::new(std::collections::HashMap::new()));
        let seen = ids.clone();
        // Client to server: note each request's method, then pass the bytes
        // on (in that order: the answer may come back before a later note).
        std::thread::spawn(move || {
            each_chunk(&mut c_in, |bytes| {
                from_client.feed(bytes);
                while let Ok(Some(Message::Request { id, method, .. })) = from_client.next_message()
                {
                    seen.lock().unwrap().insert(id, method);
                }
                s_out.write_all(bytes).is_ok()
            });
        });
        // Server to client: re-encode each answer, lying about `method`.
        let mut to_client = client;
        let mut d = Decoder::new(Limits::default());
        each_chunk(&mut server, |bytes| {
            d.feed(bytes);
            while let Ok(Some(Message::Response { id, error, result })) = d.next_message() {
                let asked = id.and_then(|i| ids.lock().unwrap().get(&i).cloned());
                let result = if asked.as_deref() == Some(method) {
                    lie.clone()
                } else {
                    result
                };
                let mut out = Vec::new();
                Message::Response { id, error, result }.encode(&mut out);
                if to_client.write_all(&out).is_err() {
                    return false;
                }
            }
            true
        });
    })
}

/// Reads `from` (each read waiting at most the server's life) until it
/// closes, handing each chunk read to `chunk`, which says whether to go on.
fn each_chunk(from: &mut TcpStream, mut chunk: impl FnMut(&[u8]) -> bool) {
    from.set_read_timeout(Some(SERVER_LIFE)).unwrap();
    let mut buf = [0u8; 65536];
    while let Ok(n) = from.read(&mut buf) {
        if n == 0 || !chunk(&buf[..n]) {
            break;
        }
    }
}

#[test]
fn the_backend_refuses_images_of_another_size_than_the_camera() {
    let sim = EmbeddedSim::load(
        "tiny",
        SimConfig {
            width: 16,
            height: 12,
            ..SimConfig::default()
        },
    )
    .unwrap();
    let h = Server::bind(sim, 1, "127.0.0.1:0").unwrap().spawn();
    // An image list whose one image claims 4294967295 x 4294967295 pixels
    // with 3 bytes of data (w * h * 3 overflows usize).
    let mut image = std::collections::BTreeMap::new();
    image.insert("width", Value::from(u32::MAX));
    image.insert("height", Value::from(u32::MAX));
    image.insert("image_data_uint8", Value::Binary(vec![1, 2, 3]));
    let lie = Value::Array(vec![Value::Map(
        image
            .into_iter()
            .map(|(k, v)| (Value::from(k), v))
            .collect(),
    )]);
    let addr = lying_proxy(h.local_addr().to_string(), "simGetImages", lie);
    // The answers come from a real server through the proxy: a generous
    // call timeout (no timing check), so that a loaded machine's slow
    // answers are not taken for the refusal under test.
    let cfg = AirSimConfig {
        call_timeout_s: 10.0,
        ..quick(&addr)
    };
    // The camera is learnt from the first image at connect.
    let e = AirSimSim::connect(&cfg)
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert_names(&e, &["4294967295x4294967295", "at most 4096"]);
    drop(h);
}

#[test]
fn a_capture_of_another_size_than_the_camera_is_refused() {
    // What the backend does with each image of a capture: a scene image of
    // 8x6 (with its 144 bytes) for the 16x12 camera learnt at connect.
    let camera = skyfollow_sim::CameraSpec {
        width: 16,
        height: 12,
        fov_h: 1.5,
    };
    let r = skyfollow_airsim::types::ImageResponse {
        width: 8,
        height: 6,
        image_data_uint8: serde_bytes::ByteBuf::from(vec![0; 8 * 6 * 3]),
        ..Default::default()
    };
    let mut frame = skyfollow_sim::Frame::default();
    let e = skyfollow_airsim::backend::decode_image(&r, ImageType::Scene, &camera, &mut frame)
        .unwrap_err();
    assert!(e.contains("8x6") && e.contains("16x12"), "{e}");
    assert!(frame.scene.is_none());
}
