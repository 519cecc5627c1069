use skyfollow_sim::{EmbeddedSim, SimConfig};
use skyfollow_task::eval::run_episode;
use skyfollow_task::*;
fn main() {
    let world = std::env::args().nth(1).unwrap_or("hallway".into());
    let n: u64 = std::env::args()
        .nth(2)
        .map(|s| s.parse().unwrap())
        .unwrap_or(10);
    let sim = EmbeddedSim::load(&world, SimConfig::default()).unwrap();
    let mut env = FollowEnv::new(
        sim,
        GroundTruthDetector::new(GroundTruthConfig::default()).unwrap(),
        TaskConfig::default(),
    )
    .unwrap();
    let commands: Vec<_> = (0..env.action_count())
        .filter_map(|a| env.command(a))
        .collect();
    let mut servo = ServoPolicy::new(policy::ServoConfig::default(), commands, 20.0);
    let mut all = vec![];
    for i in 0..n {
        let mut lastd = 0.0;
        let mut last_pos = glam::Vec3::ZERO;
        let e = run_episode(&mut env, &mut servo, 1000 + i, |_, _, s| {
            lastd = s.info.person_distance.unwrap_or(-1.0);
            last_pos = s.info.drone.position;
        })
        .unwrap();
        let obj = env.last_frame().collision.object_id;
        eprintln!(
            "servo ep len {} ret {:.1} coll {} obj {} dist {:.2} pos {:?} track {:.2}",
            e.length,
            e.episode_return,
            e.collided,
            obj,
            lastd,
            last_pos,
            e.tracking_rate()
        );
        all.push(e);
    }
    println!(
        "{:?}",
        EvalSummary::from_episodes("servo".into(), 1000, &all)
    );
    let mut rnd = RandomPolicy::new(8);
    let s = evaluate(&mut env, &mut rnd, n as usize, 1000, |_| {}).unwrap();
    println!("{:?}", s);
}
