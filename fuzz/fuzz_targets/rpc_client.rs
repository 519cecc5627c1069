//! The client's side: bytes from a server go through the stream decoder,
//! and every result is converted into each type the client asks for
//! (`AirSimClient::call_as`) and, for image lists, into the frames the
//! AirSim backend builds (`backend::decode_image`). A server is outside
//! input: a wrong type, a wrong size or a malformed stream must be an
//! error, never a panic or an unbounded allocation.
#![no_main]

use libfuzzer_sys::fuzz_target;
use rmpv::Value;
use skyfollow_airsim::backend::decode_image;
use skyfollow_airsim::rpc::{from_value, Decoder, Limits, Message};
use skyfollow_airsim::types::*;
use skyfollow_sim::{CameraSpec, Frame, ImageType};

fn results(v: &Value) {
    let _ = from_value::<bool>(v.clone());
    let _ = from_value::<i64>(v.clone());
    let _ = from_value::<Pose>(v.clone());
    let _ = from_value::<CollisionInfo>(v.clone());
    let _ = from_value::<MultirotorState>(v.clone());
    let _ = from_value::<CameraInfo>(v.clone());
    let _ = from_value::<Vec<String>>(v.clone());
    let _ = from_value::<Vec<DetectionInfo>>(v.clone());
    if let Ok(images) = from_value::<Vec<ImageResponse>>(v.clone()) {
        let camera = CameraSpec {
            width: 16,
            height: 12,
            fov_h: 1.5,
        };
        let mut frame = Frame::default();
        for (r, t) in images.iter().zip([
            ImageType::DepthPerspective,
            ImageType::Scene,
            ImageType::Segmentation,
            ImageType::DepthPlanar,
        ]) {
            let _ = decode_image(r, t, &camera, &mut frame);
        }
    }
}

fuzz_target!(|data: &[u8]| {
    let mut decoder = Decoder::new(Limits::default());
    let Some((&chunk, rest)) = data.split_first() else {
        return;
    };
    for read in rest.chunks(chunk as usize + 1) {
        decoder.feed(read);
        loop {
            match decoder.next_message() {
                Ok(Some(Message::Response { error, result, .. })) => {
                    let _ = error.as_str().map(str::len);
                    results(&result);
                }
                Ok(Some(_)) => {}
                Ok(None) => break,
                Err(e) => {
                    let _ = e.to_string();
                    if decoder.is_failed() {
                        return;
                    }
                }
            }
        }
    }
});
