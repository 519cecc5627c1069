//! A real (short) episode of the servo follower in the embedded simulator,
//! recorded and decoded back.

use image::AnimationDecoder;
use skyfollow_sim::{EmbeddedSim, SimConfig, Simulator};
use skyfollow_task::policy::ServoConfig;
use skyfollow_task::{FollowEnv, GroundTruthConfig, GroundTruthDetector, ServoPolicy, TaskConfig};
use skyfollow_viz::{record_episode, world_map, write_gif, RecordStyle};

#[test]
fn a_servo_episode_in_the_tiny_world_records_and_decodes() {
    let task = TaskConfig {
        max_steps: 12,
        ..TaskConfig::default()
    };
    let sim = EmbeddedSim::load("tiny", SimConfig::default()).unwrap();
    let camera = sim.camera();
    let detector = GroundTruthDetector::new(GroundTruthConfig::default()).unwrap();
    let mut env = FollowEnv::new(sim, detector, task.clone()).unwrap();
    let commands = (0..env.action_count())
        .filter_map(|a| env.command(a))
        .collect();
    let mut policy = ServoPolicy::new(ServoConfig::default(), commands, task.observation.d_max);
    let (records, stats) = record_episode(&mut env, &mut policy, 1).unwrap();
    assert_eq!(records.len(), stats.length);
    assert!(
        records.iter().any(|r| r.bbox.is_some()),
        "the person is never seen"
    );
    assert!(records.iter().all(|r| r.depth.width == camera.width));
    let ret: f32 = records.iter().map(|r| r.reward).sum();
    assert!((records.last().unwrap().episode_return - ret).abs() < 1e-4);

    let path = std::env::temp_dir().join(format!("skyfollow-viz-servo-{}.gif", std::process::id()));
    let map = world_map(env.sim().world(), Some(camera), 30.0);
    let gif = write_gif(&path, &records, &RecordStyle::default(), map).unwrap();
    assert_eq!(gif.frames, records.len());
    let file = std::io::BufReader::new(std::fs::File::open(&path).unwrap());
    let frames = image::codecs::gif::GifDecoder::new(file)
        .unwrap()
        .into_frames()
        .collect_frames()
        .unwrap();
    assert_eq!(frames.len(), records.len());
    assert!(frames
        .iter()
        .all(|f| f.buffer().dimensions() == (gif.width, gif.height)));
    std::fs::remove_file(&path).unwrap();
}
