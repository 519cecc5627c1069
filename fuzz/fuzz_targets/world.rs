//! A world file through everything `skyfollow preview` does with it: parse
//! and validate, build the simulator (collision compound, ray-cast scene),
//! reset, take off, capture depth, scene and segmentation, and draw the
//! preview with its top-down map. A world file is user input: sizes the
//! loader accepts must be sizes these steps can afford.
#![no_main]

use libfuzzer_sys::fuzz_target;
use skyfollow_sim::{EmbeddedSim, ImageType, SimConfig, Simulator, World};
use skyfollow_viz::{preview, MapView};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(world) = World::from_toml(text, "fuzz.toml") else {
        return;
    };
    let config = SimConfig {
        width: 16,
        height: 12,
        ..SimConfig::default()
    };
    let Ok(mut sim) = EmbeddedSim::new(world, config) else {
        return;
    };
    if sim.reset(1).is_err() || sim.takeoff().is_err() {
        return;
    }
    let Ok(frame) = sim.capture(&[
        ImageType::DepthPerspective,
        ImageType::Scene,
        ImageType::Segmentation,
    ]) else {
        return;
    };
    let view = MapView {
        drone: Some(frame.vehicle.pose),
        camera: frame.camera,
        person: frame.person,
        ..MapView::new(sim.world())
    };
    // The panel width `skyfollow preview` uses for a 16-pixel camera.
    let _ = preview(&frame, &view, 252);
});
