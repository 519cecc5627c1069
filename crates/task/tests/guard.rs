//! The guard round a follower: it vetoes flights into what the drone has
//! seen, and into what it has not when told to, and leaves safe actions be.

use skyfollow_sim::drone::FlightModel;
use skyfollow_sim::{EmbeddedSim, SimConfig, Simulator};
use skyfollow_task::eval::run_episode;
use skyfollow_task::{
    ActionSpec, Airframe, EpisodeEnd, EpisodeStats, FollowEnv, GroundTruthConfig,
    GroundTruthDetector, Guard, GuardConfig, Observation, Policy, StepInfo, TaskConfig,
    UnknownSpace,
};

type Env = FollowEnv<EmbeddedSim, GroundTruthDetector>;

/// The tiny world with the 17-action table (index 2: forward 1 m/s turning
/// left at 30 deg/s; 13: backward 2 m/s; 14: hover).
fn env() -> Env {
    let task = TaskConfig {
        actions: ActionSpec::backward_table(),
        ..TaskConfig::default()
    };
    let sim = EmbeddedSim::load("tiny", SimConfig::default()).unwrap();
    FollowEnv::new(
        sim,
        GroundTruthDetector::new(GroundTruthConfig::default()).unwrap(),
        task,
    )
    .unwrap()
}

/// A fixed action.
struct Always(usize);
impl Policy for Always {
    fn name(&self) -> String {
        format!("always-{}", self.0)
    }
    fn act(&mut self, _: &Observation, _: &StepInfo) -> usize {
        self.0
    }
}

fn guarded(e: &Env, action: usize, cfg: GuardConfig) -> Guard<Always> {
    let sim = SimConfig::default();
    let airframe = Airframe {
        flight: FlightModel::from_config(&sim),
        radius: sim.drone_radius,
        control_period: e.config().control_period,
        fov_h: e.sim().camera().fov_h,
        d_max: e.config().observation.d_max,
        depth_rows: 0..e.config().observation.height,
    };
    let commands = (0..e.action_count()).filter_map(|a| e.command(a)).collect();
    Guard::new(Always(action), cfg, commands, airframe)
}

fn run(e: &mut Env, p: &mut impl Policy) -> EpisodeStats {
    run_episode(e, p, 3, |_, _, _| {}).unwrap()
}

#[test]
fn a_turn_into_the_wall_ahead_is_vetoed() {
    let mut e = env();
    let bare = run(&mut e, &mut Always(2));
    assert_eq!(bare.end, EpisodeEnd::WorldCollision, "{bare:?}");
    let mut g = guarded(&e, 2, GuardConfig::default());
    let s = run(&mut e, &mut g);
    assert_ne!(s.end, EpisodeEnd::WorldCollision, "{s:?}");
    assert!(g.overrides() > 0);
}

#[test]
fn backing_into_space_never_seen_is_vetoed_only_when_unknown_is_blocked() {
    let mut e = env();
    let free = GuardConfig {
        person_speed: -1.0,
        ..GuardConfig::default()
    };
    let mut g = guarded(&e, 13, free.clone());
    let s = run(&mut e, &mut g);
    assert_eq!(s.end, EpisodeEnd::WorldCollision, "{s:?}");
    let blocked = GuardConfig {
        unknown: UnknownSpace::Blocked,
        ..free
    };
    let mut g = guarded(&e, 13, blocked);
    let s = run(&mut e, &mut g);
    assert_ne!(s.end, EpisodeEnd::WorldCollision, "{s:?}");
}

#[test]
fn hovering_clear_of_everything_is_left_alone() {
    let mut e = env();
    let bare = run(&mut e, &mut Always(14));
    let cfg = GuardConfig {
        person_speed: -1.0,
        ..GuardConfig::default()
    };
    let mut g = guarded(&e, 14, cfg);
    assert_eq!(run(&mut e, &mut g), bare);
    assert_eq!(g.overrides(), 0);
}

#[test]
fn a_person_the_boxes_lost_is_remembered_for_person_memory_seconds() {
    // Seen at reset, then no box for a second (a detector's miss) while
    // the drone stands 1.2 m short of where they were: flying on at 2 m/s
    // is vetoed only while they are remembered.
    let mut e = env();
    let (obs, seen) = e.reset(3).unwrap();
    assert!(
        seen.detected(),
        "the tiny world's person is in view at reset"
    );
    let person = seen.person.unwrap().position;
    let mut lost = seen.clone();
    lost.detection = None;
    lost.step = 4;
    let to = (person - seen.drone.position).truncate();
    let stop = to.length() - 1.2;
    lost.drone.position += (to.normalize() * stop).extend(0.0);
    lost.drone.yaw = to.y.atan2(to.x);
    let flies_on = |memory: f32| {
        let cfg = GuardConfig {
            person_memory: memory,
            ..GuardConfig::default()
        };
        let mut g = guarded(&e, 1, cfg);
        g.act(&obs, &seen);
        g.act(&obs, &lost) == 1
    };
    assert!(flies_on(0.0), "forgotten with the box");
    assert!(!flies_on(2.0), "remembered for 2 s");
    assert!(flies_on(0.5), "a second later, past a memory of 0.5 s");
}

#[test]
fn lost_for_search_after_seconds_it_turns_the_way_the_person_went() {
    // Seen at reset; then no box for 5 s, the drone turned so that the
    // person's last place lies 1 rad to its left (or right). The follower
    // hovers; the guard's search turns it the way they went (4: forward
    // 0.25 m/s turning left at 60 deg/s, 5: right), and keeps that way
    // once the bearing changes sign, until a box comes back.
    let mut e = env();
    let (obs, seen) = e.reset(3).unwrap();
    assert!(seen.detected());
    let person = seen.person.unwrap().position;
    let to = (person - seen.drone.position).truncate();
    let lost_at = |step: usize, turned: f32| {
        let mut lost = seen.clone();
        lost.detection = None;
        lost.step = step;
        lost.drone.yaw = to.y.atan2(to.x) + turned;
        lost
    };
    let cfg = |search_after: f32| GuardConfig {
        search_after,
        ..GuardConfig::default()
    };
    for (turned, way) in [(1.0, 4), (-1.0, 5)] {
        let mut g = guarded(&e, 14, cfg(4.0));
        g.act(&obs, &seen);
        assert_eq!(g.act(&obs, &lost_at(8, turned)), 14, "2 s: not yet");
        assert_eq!(g.act(&obs, &lost_at(20, turned)), way, "5 s: searching");
        assert_eq!(g.act(&obs, &lost_at(21, -turned)), way, "the same way");
        let mut back = seen.clone();
        back.step = 22;
        assert_eq!(g.act(&obs, &back), 14, "found: the follower's again");
    }
    let mut off = guarded(&e, 14, cfg(0.0));
    off.act(&obs, &seen);
    assert_eq!(off.act(&obs, &lost_at(20, 1.0)), 14, "off by default");
}
