//! The privileged planner in small scenes: what it must survive and regain.

use skyfollow_sim::{EmbeddedSim, SimConfig, Simulator, World};
use skyfollow_task::eval::run_episode;
use skyfollow_task::{
    ActionSpec, EpisodeEnd, EpisodeStats, FollowEnv, GroundTruthConfig, GroundTruthDetector,
    PlannerConfig, PlannerPolicy, TaskConfig,
};

type Env = FollowEnv<EmbeddedSim, GroundTruthDetector>;

fn env(world: World, steps: usize) -> Env {
    let task = TaskConfig {
        actions: ActionSpec::backward_table(),
        max_steps: steps,
        ..TaskConfig::default()
    };
    let sim = EmbeddedSim::new(world, SimConfig::default()).unwrap();
    FollowEnv::new(
        sim,
        GroundTruthDetector::new(GroundTruthConfig::default()).unwrap(),
        task,
    )
    .unwrap()
}

fn planner(e: &Env, cfg: PlannerConfig) -> PlannerPolicy {
    let commands = (0..e.action_count()).filter_map(|a| e.command(a)).collect();
    let cam = e.sim().camera();
    let seen = skyfollow_task::seen::FrameGeometry::of(&e.config().observation, cam.fov_h);
    PlannerPolicy::new(
        cfg,
        commands,
        e.config().control_period,
        cam.fov_h,
        (cam.width, cam.height),
    )
    .with_seen(seen)
}

/// The materials every test world here uses (boxes are `block`).
const MATERIALS: &str = r#"
[materials]
floor = { color = [140, 130, 115], checker = 1.0 }
wall = { color = [210, 205, 190] }
ceiling = { color = [230, 230, 235] }
block = { color = [150, 110, 170] }
"#;

/// One episode of the planner in `world` (a world file without its
/// materials), with the drone's positions.
fn fly(world: &str, seed: u64, steps: usize) -> (EpisodeStats, Vec<glam::Vec3>, Vec<usize>) {
    let (stats, path, actions, _) = fly_with(PlannerConfig::default(), world, seed, steps);
    (stats, path, actions)
}

/// [`fly`] with `cfg`; also the steps that flew faster than 0.3 m/s in a
/// direction outside the camera's horizontal field of view.
fn fly_with(
    cfg: PlannerConfig,
    world: &str,
    seed: u64,
    steps: usize,
) -> (EpisodeStats, Vec<glam::Vec3>, Vec<usize>, usize) {
    let world = World::from_toml(&format!("{world}{MATERIALS}"), "test").unwrap();
    let mut e = env(world, steps);
    let mut p = planner(&e, cfg);
    let half_fov = e.sim().camera().fov_h / 2.0;
    let (mut path, mut actions, mut blind) = (Vec::new(), Vec::new(), 0);
    let stats = run_episode(&mut e, &mut p, seed, |_, a, s| {
        path.push(s.info.drone.position);
        actions.push(a);
        let t = s
            .info
            .truth
            .as_ref()
            .expect("the embedded simulator gives its truth");
        let v = t.drone.velocity.truncate();
        let off = (v.y.atan2(v.x) - t.drone.pose.yaw + std::f32::consts::PI)
            .rem_euclid(std::f32::consts::TAU)
            - std::f32::consts::PI;
        blind += usize::from(v.length() > 0.3 && off.abs() > half_fov);
    })
    .unwrap();
    (stats, path, actions, blind)
}

/// The steps the planner flies blind in the dead end, where the person
/// walks into the drone, with `cfg` (`what` names it); it must survive.
fn blind_in_dead_end(cfg: PlannerConfig, what: &str) -> usize {
    let (s, _, _, blind) = fly_with(cfg, DEAD_END, 1, 400);
    assert_eq!(s.end, EpisodeEnd::Truncated, "{what}: {s:?}");
    blind
}

/// `w_blind` keeps the planner's flight where its camera looks: in the
/// dead end it backs off blind less often than without it, and survives.
#[test]
fn w_blind_keeps_the_flight_in_view() {
    let free = blind_in_dead_end(PlannerConfig::default(), "w_blind 0");
    let cfg = PlannerConfig {
        w_blind: 2.0,
        ..PlannerConfig::default()
    };
    let kept = blind_in_dead_end(cfg, "w_blind 2");
    assert!(
        kept < free,
        "blind steps: {kept} with w_blind 2, {free} without"
    );
}

/// `w_unseen` keeps the planner out of space its camera never showed: in
/// the dead end it backs off blind (into the corridor it has not looked
/// down since it turned) less often than without it, and survives.
#[test]
fn w_unseen_keeps_the_flight_in_seen_space() {
    let free = blind_in_dead_end(PlannerConfig::default(), "w_unseen 0");
    let cfg = PlannerConfig {
        w_unseen: 4.0,
        ..PlannerConfig::default()
    };
    let kept = blind_in_dead_end(cfg, "w_unseen 4");
    assert!(
        kept < free,
        "blind steps: {kept} with w_unseen 4, {free} without"
    );
}

/// A 12 m corridor closed at both ends: the person walks to the end, turns
/// back and walks into the drone (the article's hard case), again and again.
const DEAD_END: &str = r#"
name = "dead-end"
[room]
size = [12.0, 3.0, 3.0]
[person]
pause_probability = 0.0
[route]
mode = "ping-pong"
waypoints = [[1.5, 1.5], [10.5, 1.5]]
"#;

/// The planner flies the whole budget in each seed's episode of `world`
/// and keeps the person in view more than `min_follow` of it.
fn assert_follows(world: &str, seeds: &[u64], steps: usize, min_follow: f64) {
    for &seed in seeds {
        let (s, _, _) = fly(world, seed, steps);
        assert_eq!(s.end, EpisodeEnd::Truncated, "seed {seed}: {s:?}");
        let rate = s.follow_rate();
        assert!(rate > min_follow, "seed {seed}: follow rate {rate}");
    }
}

#[test]
fn it_survives_the_person_turning_back_in_a_dead_end() {
    assert_follows(DEAD_END, &[1, 2, 3], 400, 0.7);
}

/// A room with a wide pillar the person walks round: the pillar comes
/// between the drone and the person unless the drone goes round too.
const PILLAR: &str = r#"
name = "pillar"
[room]
size = [12.0, 12.0, 3.0]
[[box]]
name = "pillar"
center = [6.0, 6.0]
size = [3.0, 3.0, 3.0]
material = "block"
[person]
pause_probability = 0.0
[route]
mode = "loop"
waypoints = [[3.0, 3.0], [9.0, 3.0], [9.0, 9.0], [3.0, 9.0]]
"#;

#[test]
fn it_keeps_a_person_walking_round_a_pillar_in_view() {
    assert_follows(PILLAR, &[1, 2], 400, 0.85);
}

/// A corridor with a beam across it whose underside is 1.9 m up: the
/// person walks under it; the drone must pass below (at most about 1.55 m).
const LOW_BEAM: &str = r#"
name = "low-beam"
[room]
size = [16.0, 3.0, 3.0]
[[box]]
name = "beam"
center = [8.0, 1.5]
size = [0.4, 3.0, 1.1]
elevation = 1.9
material = "block"
[person]
pause_probability = 0.0
speed = [1.2, 1.2]
[route]
mode = "loop"
waypoints = [[2.0, 1.5], [14.5, 1.5]]
"#;

#[test]
fn it_passes_under_a_low_beam() {
    let (s, path, _) = fly(LOW_BEAM, 4, 240);
    assert_eq!(s.end, EpisodeEnd::Truncated, "{s:?}");
    // It went past the beam (x = 8) at some point, without touching it.
    assert!(path.iter().any(|p| p.x > 9.0), "never passed the beam");
}

#[test]
fn the_planner_is_deterministic() {
    let (a, _, acts_a) = fly(PILLAR, 7, 120);
    let (b, _, acts_b) = fly(PILLAR, 7, 120);
    assert_eq!(acts_a, acts_b);
    assert_eq!(a, b);
}
