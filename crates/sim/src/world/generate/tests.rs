use super::*;
use crate::person::Person;
use crate::world::RouteMode;

fn cfg() -> GeneratorConfig {
    GeneratorConfig::default()
}

#[test]
fn first_attempt_is_valid_by_construction() {
    // The retry loop is a safety net: no seed here should need it.
    let c = cfg();
    for seed in 0..200 {
        let file = draw(seed, 0, &c);
        if let Err(e) = World::from_file(file, "t") {
            panic!("seed {seed}: {e}");
        }
    }
}

#[test]
fn every_layout_and_both_route_modes_appear() {
    let c = cfg();
    let mut seen = std::collections::BTreeSet::new();
    let (mut loops, mut ping_pongs, mut stairs) = (0, 0, 0);
    for seed in 0..200 {
        let f = generate(seed, &c).unwrap();
        let layout = f
            .description
            .split(": ")
            .nth(1)
            .unwrap()
            .split(' ')
            .next()
            .unwrap()
            .to_string();
        seen.insert(layout);
        match f.route.mode.as_str() {
            "loop" => loops += 1,
            _ => ping_pongs += 1,
        }
        stairs += f.stairs.len();
    }
    assert_eq!(seen.len(), LAYOUTS.len(), "{seen:?}");
    assert!(
        loops > 20 && ping_pongs > 20 && stairs > 20,
        "{loops} {ping_pongs} {stairs}"
    );
}

#[test]
fn same_seed_same_bytes_and_toml_loads_back_to_the_same_world() {
    let c = cfg();
    for seed in [0, 7, 123_456_789] {
        let a = to_toml(&generate(seed, &c).unwrap(), "x");
        let b = to_toml(&generate(seed, &c).unwrap(), "x");
        assert_eq!(a, b);
        let direct = World::from_file(generate(seed, &c).unwrap(), "w").unwrap();
        let parsed = World::from_toml(&a, "w").unwrap();
        assert_eq!(direct, parsed, "seed {seed}: TOML lost something");
        assert!(!a.contains("0000001"), "f32 noise in the file:\n{a}");
    }
    assert_ne!(
        to_toml(&generate(1, &c).unwrap(), ""),
        to_toml(&generate(2, &c).unwrap(), "")
    );
}

/// The waypoints the person reaches, in order, repeats collapsed.
fn visits(world: &World, seed: u64, seconds: f32) -> Vec<usize> {
    let mut p = Person::new(world, seed);
    let reach = 0.3 + world.person.detour + 0.05;
    let mut out: Vec<usize> = Vec::new();
    let dt = 0.05;
    for _ in 0..(seconds / dt) as usize {
        p.step(world, dt);
        if let Some(i) = world
            .route
            .waypoints
            .iter()
            .position(|w| w.distance(p.xy) < reach)
        {
            if out.last() != Some(&i) {
                out.push(i);
            }
        }
    }
    out
}

#[test]
fn ping_pong_routes_turn_back_and_loops_close() {
    let c = cfg();
    let (mut pp, mut lp) = (0, 0);
    for seed in 0..60 {
        let w = generate_world(seed, &c).unwrap();
        let n = w.route.waypoints.len();
        let length: f32 = w
            .route
            .waypoints
            .windows(2)
            .map(|p| p[0].distance(p[1]))
            .sum();
        let v = visits(&w, seed, 3.0 * length / w.person.speed[0] + 60.0);
        match w.route.mode {
            RouteMode::PingPong => {
                pp += 1;
                // A turn-back: the end waypoint with the same neighbour on both sides.
                let turned = v
                    .windows(3)
                    .any(|t| (t[1] == n - 1 || t[1] == 0) && t[0] == t[2]);
                assert!(
                    turned,
                    "seed {seed}: no turn-back in {v:?} ({})",
                    w.description
                );
            }
            RouteMode::Loop => {
                lp += 1;
                let closed = v.windows(2).any(|t| t[0] == n - 1 && t[1] == 0);
                assert!(
                    closed,
                    "seed {seed}: loop never closes in {v:?} ({})",
                    w.description
                );
                assert!(
                    !v.windows(3).any(|t| t[0] == t[2]),
                    "seed {seed}: a loop turned back: {v:?}"
                );
            }
        }
    }
    assert!(pp > 5 && lp > 5);
}

fn key_of(c: GeneratorConfig) -> String {
    c.validate().unwrap_err().to_string()
}

#[test]
fn bad_input_names_the_key() {
    let cases = [
        // A negative size range, then min > max.
        (
            GeneratorConfig {
                room_width: [-3.0, 5.0],
                ..cfg()
            },
            "`room_width`",
            "-3",
        ),
        (
            GeneratorConfig {
                corridor_length: [30.0, 20.0],
                ..cfg()
            },
            "`corridor_length`",
            "min <= max",
        ),
        // Impossible: a corridor narrower than the person's route needs, a
        // room lower than the person.
        (
            GeneratorConfig {
                corridor_width: [1.0, 3.0],
                ..cfg()
            },
            "`corridor_width`",
            "person",
        ),
        (
            GeneratorConfig {
                room_height: [1.5, 3.0],
                ..cfg()
            },
            "`room_height`",
            "1.5",
        ),
        (
            GeneratorConfig {
                layouts: vec!["room".into(), "maze".into()],
                ..cfg()
            },
            "`layouts[1]`",
            "maze",
        ),
        (
            GeneratorConfig {
                stair_probability: 1.5,
                ..cfg()
            },
            "`stair_probability`",
            "1.5",
        ),
    ];
    for (c, key, detail) in cases {
        let e = key_of(c);
        assert!(e.contains(key) && e.contains(detail), "{e}");
    }
    let e = toml::from_str::<GeneratorConfig>("room_widht = [5.0, 9.0]\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("room_widht"), "{e}");
    // generate() refuses it too, rather than drawing from it.
    let bad = GeneratorConfig {
        pillars: [5, 2],
        ..cfg()
    };
    assert!(generate(0, &bad)
        .unwrap_err()
        .to_string()
        .contains("`pillars`"));
}

#[test]
fn a_narrow_config_still_generates_valid_worlds() {
    // The tightest corridors and rooms validate() accepts, largest detour.
    let c = GeneratorConfig {
        detour: [0.3, 0.3],
        ..cfg()
    };
    let tight = GeneratorConfig {
        corridor_width: [2.0 * c.max_clearance() + 0.2; 2],
        room_width: [(4.0 * c.max_clearance() + 1.2).max(5.0); 2],
        room_length: [(4.0 * c.max_clearance() + 2.8).max(8.0); 2],
        corridor_length: [8.0, 8.0],
        room_height: [2.2, 2.2],
        corridor_height: [2.2, 2.2],
        ..c
    };
    tight.validate().unwrap();
    for seed in 0..60 {
        if let Err(e) = World::from_file(draw(seed, 0, &tight), "t") {
            panic!("seed {seed}: {e}");
        }
    }
}
