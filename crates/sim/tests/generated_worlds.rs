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

/// The cost of a generated world per episode against the episode itself
/// (docs/worlds.md quotes it): `cargo test -p skyfollow-sim --release
/// --test generated_worlds -- --ignored --nocapture`.
#[test]
#[ignore]
fn cost_of_a_generated_world_per_episode() {
    use std::time::Instant;
    let cfg = GeneratorConfig::default();
    let n = 200u64;
    let t = Instant::now();
    for seed in 0..n {
        skyfollow_sim::world::generate::generate_world(seed, &cfg).unwrap();
    }
    let per_world = t.elapsed().as_secs_f64() / n as f64;
    let source = WorldSource::from_spec("generated", &WorldsConfig::default()).unwrap();
    let mut sim = EmbeddedSim::from_source(source, SimConfig::default()).unwrap();
    let t = Instant::now();
    for seed in 0..n {
        sim.reset(seed).unwrap();
    }
    let per_reset = t.elapsed().as_secs_f64() / n as f64;
    // A 300-step episode at 4 Hz with the default 84x84 camera.
    let (episodes, steps) = (5u64, 300);
    let t = Instant::now();
    for e in 0..episodes {
        sim.reset(e).unwrap();
        sim.takeoff().unwrap();
        for _ in 0..steps {
            sim.apply(
                VelocityCommand {
                    forward: 0.5,
                    vertical: 0.0,
                    yaw_rate: 0.3,
                },
                0.25,
            )
            .unwrap();
            sim.capture(&[ImageType::DepthPerspective, ImageType::Segmentation])
                .unwrap();
        }
    }
    let per_episode = t.elapsed().as_secs_f64() / episodes as f64;
    println!(
        "generate + validate a world: {:.3} ms; reset into a new generated world: {:.3} ms; \
         a {steps}-step episode (simulator only): {:.1} ms; the world is {:.2}% of the episode",
        per_world * 1e3,
        per_reset * 1e3,
        per_episode * 1e3,
        100.0 * per_reset / per_episode
    );
}
