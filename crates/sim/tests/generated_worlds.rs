//! Generated worlds through the public API: written as TOML, loaded back,
//! flown in; and the per-episode world source.

use skyfollow_sim::world::generate::{generate, to_toml};
use skyfollow_sim::world::{GeneratorConfig, WorldSource, WorldsConfig};
use skyfollow_sim::{EmbeddedSim, ImageType, SimConfig, Simulator, VelocityCommand, World};

fn small() -> SimConfig {
    SimConfig {
        width: 16,
        height: 16,
        ..SimConfig::default()
    }
}

#[test]
fn two_hundred_generated_seeds_load_and_fly() {
    let cfg = GeneratorConfig::default();
    for seed in 0..200u64 {
        let text = to_toml(&generate(seed, &cfg).unwrap(), "test");
        let world = World::from_toml(&text, &format!("seed {seed}"))
            .unwrap_or_else(|e| panic!("seed {seed}: {e}\n{text}"));
        let mut sim =
            EmbeddedSim::new(world, small()).unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        for episode in [seed, seed + 1000] {
            sim.reset(episode)
                .unwrap_or_else(|e| panic!("seed {seed}: {e}"));
            sim.takeoff().unwrap();
            assert!(
                !sim.collision().has_collided,
                "seed {seed}: collided on takeoff"
            );
            for _ in 0..3 {
                sim.apply(
                    VelocityCommand {
                        forward: 0.5,
                        vertical: 0.0,
                        yaw_rate: 0.0,
                    },
                    0.25,
                )
                .unwrap();
            }
            let f = sim
                .capture(&[ImageType::DepthPerspective, ImageType::Segmentation])
                .unwrap();
            assert!(f.depth_perspective.is_some() && f.segmentation.is_some());
        }
    }
}

#[test]
fn generated_source_draws_the_world_of_each_episode_seed() {
    let worlds = WorldsConfig {
        seeds: [500, 510],
        ..WorldsConfig::default()
    };
    let source = WorldSource::from_spec("generated", &worlds).unwrap();
    let mut sim = EmbeddedSim::from_source(source, small()).unwrap();
    sim.reset(3).unwrap();
    assert_eq!(sim.world_seed(), Some(503));
    assert_eq!(sim.world().name, "generated-503");
    let first = sim.world().clone();
    sim.reset(14).unwrap();
    assert_eq!(sim.world_seed(), Some(504));
    assert_ne!(sim.world(), &first);
    // The same episode seed, the same world and start, whatever came before.
    sim.reset(13).unwrap();
    let a = (
        sim.world().clone(),
        sim.drone_state().pose,
        sim.person_pose(),
    );
    sim.reset(5).unwrap();
    sim.reset(13).unwrap();
    assert_eq!(
        a,
        (
            sim.world().clone(),
            sim.drone_state().pose,
            sim.person_pose()
        )
    );
    // `generated` by name uses the default [worlds].
    let sim = EmbeddedSim::load("generated", small()).unwrap();
    assert_eq!(sim.world_seed(), Some(0));
}

#[test]
fn bad_worlds_config_names_the_key() {
    let worlds = WorldsConfig {
        seeds: [10, 10],
        ..WorldsConfig::default()
    };
    let e = WorldSource::from_spec("generated", &worlds)
        .unwrap_err()
        .to_string();
    assert!(e.contains("worlds.seeds"), "{e}");
    let mut worlds = WorldsConfig::default();
    worlds.generator.room_width = [-1.0, 4.0];
    let e = WorldSource::from_spec("generated", &worlds)
        .unwrap_err()
        .to_string();
    assert!(e.contains("worlds.generator.room_width"), "{e}");
}
