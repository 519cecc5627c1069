//! Recording a live episode: runs a policy on a [`FollowEnv`] through the
//! task's own episode loop and keeps a [`StepRecord`] per step, ready for
//! [`crate::record::write_gif`]. This is what `skyfollow record` needs, for
//! any backend and any policy (random, servo, a trained agent).

use crate::images::scene_to_rgb;
use crate::record::{action_label, StepRecord};
use skyfollow_sim::Simulator;
use skyfollow_task::eval::{run_episode, EpisodeStats};
use skyfollow_task::{Detector, EnvError, FollowEnv, Policy};

/// Runs one episode of `policy` from `seed` (until collision or the task's
/// `max_steps`) and returns one record per step, with the episode's stats.
pub fn record_episode<S: Simulator, D: Detector, P: Policy + ?Sized>(
    env: &mut FollowEnv<S, D>,
    policy: &mut P,
    seed: u64,
) -> Result<(Vec<StepRecord>, EpisodeStats), EnvError> {
    let mut records = Vec::new();
    let mut episode_return = 0.0;
    let stats = run_episode(env, policy, seed, |env, action, step| {
        episode_return += step.reward;
        let info = &step.info;
        records.push(StepRecord {
            step: info.step,
            // `step` already failed with NoDepth if the backend sent none.
            depth: env
                .last_frame()
                .depth_perspective
                .clone()
                .unwrap_or_default(),
            bbox: info.detection.as_ref().map(|d| d.bbox),
            scene: env.last_frame().scene.as_ref().map(scene_to_rgb),
            drone: info.drone,
            person: info.person,
            reward: step.reward,
            episode_return,
            action: Some(action),
            action_label: env
                .command(action)
                .map(|c| action_label(&c))
                .unwrap_or_default(),
            collided: info.collided,
        });
    })?;
    Ok((records, stats))
}
