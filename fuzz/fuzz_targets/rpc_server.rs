//! `skyfollow serve`'s side of a connection: the bytes a client sends go
//! through the stream decoder and every request through the method handlers
//! of a served `tiny` world, exactly as on a socket (server::Session).
//!
//! The input is split at random-looking points into several reads, so that
//! messages arrive in pieces and several to a read, as over TCP. Whatever
//! arrives, the server must answer or close, never panic, hang or
//! allocate without bound.
#![no_main]

use libfuzzer_sys::fuzz_target;
use skyfollow_airsim::server::Session;
use skyfollow_sim::{EmbeddedSim, SimConfig};

fuzz_target!(|data: &[u8]| {
    // A small camera keeps image requests cheap; the code paths are the same.
    let config = SimConfig {
        width: 16,
        height: 12,
        ..SimConfig::default()
    };
    let sim = EmbeddedSim::load("tiny", config).expect("the built-in world loads");
    let mut session = Session::new(sim, 0).expect("a session starts");
    // The first byte sets the read size (1 to 256 bytes).
    let Some((&chunk, rest)) = data.split_first() else {
        return;
    };
    for read in rest.chunks(chunk as usize + 1) {
        let _ = session.feed(read);
        if session.is_closed() {
            break;
        }
    }
});
