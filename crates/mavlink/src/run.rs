//! The flight loop of `skyfollow fly`: the follow task's episode over a
//! [`MavlinkFlight`], with the failsafe on a lost person (hold position,
//! then Hold or Land) and the end-of-flight action. Each flight ends in a
//! [`FlightEnd`]; none panics, and its cause is logged.

use crate::flight::{Camera, Fault, MavlinkFlight};
use skyfollow_task::{Detector, EpisodeStats, FollowEnv, Policy};

/// How one flight ended.
#[derive(Clone, Debug, PartialEq)]
pub enum FlightEnd {
    /// The episode budget was flown; `finish_action` was commanded.
    Completed,
    /// The drone collided; `finish_action` was commanded.
    Collided,
    /// A failsafe ended it (its reaction taken; see [`Fault`]).
    Failsafe(Fault),
}

/// A flight's numbers (the same statistics `eval` keeps) and its end.
#[derive(Clone, Debug)]
pub struct FlightOutcome {
    /// Steps, detections, collisions: `follow_rate()` as in `eval`.
    pub stats: EpisodeStats,
    /// How it ended.
    pub end: FlightEnd,
}

/// The fault of the flight, or `what` as a camera fault.
fn fault_of<C: Camera, D: Detector>(env: &FollowEnv<MavlinkFlight<C>, D>, what: String) -> Fault {
    env.sim().fault().cloned().unwrap_or(Fault::Camera(what))
}

/// Flies one episode of `policy` from `seed`: reset, arm, take off, enter
/// the following mode, then one policy step per control period until the
/// budget, a collision or a failsafe.
pub fn fly_episode<C: Camera, D: Detector, P: Policy + ?Sized>(
    env: &mut FollowEnv<MavlinkFlight<C>, D>,
    policy: &mut P,
    seed: u64,
) -> FlightOutcome {
    let outcome = fly(env, policy, seed);
    env.sim_mut().note_timing();
    outcome
}

fn fly<C: Camera, D: Detector, P: Policy + ?Sized>(
    env: &mut FollowEnv<MavlinkFlight<C>, D>,
    policy: &mut P,
    seed: u64,
) -> FlightOutcome {
    let mut stats = EpisodeStats::new(seed, env.config().max_steps);
    let (mut obs, mut info) = match env.reset(seed) {
        Ok(x) => x,
        Err(e) => {
            let end = FlightEnd::Failsafe(fault_of(env, e.to_string()));
            return FlightOutcome { stats, end };
        }
    };
    policy.reset(seed);
    let cfg = env.sim().config().clone();
    let mut lost_since: Option<f64> = None;
    loop {
        let now = env.sim().now();
        if info.detected() {
            lost_since = None;
            env.sim_mut().set_holding(false);
        } else {
            let since = *lost_since.get_or_insert(now);
            if now - since >= cfg.lost_timeout_s {
                let fault = env.sim_mut().person_lost(now - since);
                return FlightOutcome {
                    stats,
                    end: FlightEnd::Failsafe(fault),
                };
            }
            if now - since >= cfg.lost_hold_after_s {
                env.sim_mut().set_holding(true);
            }
        }
        let action = policy.act(&obs, &info);
        let step = match env.step(action) {
            Ok(s) => s,
            Err(e) => {
                let end = FlightEnd::Failsafe(fault_of(env, e.to_string()));
                return FlightOutcome { stats, end };
            }
        };
        stats.record(step.reward, &step.info, step.truncated);
        if step.terminated || step.truncated {
            env.sim_mut().finish();
            let end = if step.terminated {
                FlightEnd::Collided
            } else {
                FlightEnd::Completed
            };
            return FlightOutcome { stats, end };
        }
        obs = step.obs;
        info = step.info;
    }
}
