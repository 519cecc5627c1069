//! A run config (`--config FILE`) through parsing and the validation of
//! every section ([sim], [task], [agent], [train], [airsim], [detector]),
//! then, when it is valid, what a command builds from it first: the
//! embedded world and simulator, the detector and the follow-task Env
//! (observation buffers sized by the config). A config the validation
//! accepts must be one the program can afford to build.
#![no_main]

use libfuzzer_sys::fuzz_target;
use skyfollow_train::setup::{build_env, Backend};
use skyfollow_train::RunConfig;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(mut cfg) = RunConfig::from_toml(text, "fuzz.toml") else {
        return;
    };
    // Keep each run short: rendering cost grows with the camera, which the
    // validation bounds (up to 4096x4096 is legal but takes seconds per
    // frame); the building and the buffers are the same.
    cfg.sim.width = cfg.sim.width.min(64);
    cfg.sim.height = cfg.sim.height.min(64);
    let _ = build_env(&cfg, &Backend::Embedded);
});
