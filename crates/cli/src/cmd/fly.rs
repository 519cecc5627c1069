//! `skyfollow fly`: a policy flown on a MAVLink autopilot as a companion
//! computer (crates/mavlink, docs/flying.md). Images come from an AirSim
//! server (`--backend airsim`: a real AirSim beside PX4 SITL, or
//! `skyfollow serve --mavlink`, whose world is also the vehicle's).

use super::common::TaskArgs;
use super::eval::comparison_table;
use anyhow::{bail, Context};
use clap::Args;
use skyfollow_airsim::{AirSimConfig, AirSimSim};
use skyfollow_mavlink::{fly_episode, wire, FlightClock, FlightEnd, Link, MavlinkFlight};
use skyfollow_task::{EvalSummary, FollowEnv};
use skyfollow_train::policies::build_policy;
use skyfollow_train::setup::{build_detector, Backend};

/// Options of `skyfollow fly`.
#[derive(Args)]
pub struct FlyArgs {
    /// The autopilot's MAVLink connection: `udpin:0.0.0.0:14540` (listen,
    /// as for PX4 SITL's offboard port), `udpout:HOST:PORT`,
    /// `tcpin:`/`tcpout:HOST:PORT` or `serial:DEVICE:BAUD`.
    #[arg(long, value_name = "ADDR")]
    pub mavlink: String,
    /// `px4` (OFFBOARD) or `ardupilot` (GUIDED); overrides `fly.autopilot`.
    #[arg(long)]
    pub autopilot: Option<String>,
    /// Let fly arm the vehicle (only after the autopilot's heartbeat and a
    /// position estimate). Without it, fly waits for the pilot to arm.
    #[arg(long)]
    pub arm: bool,
    /// `servo`, `random` or a trained policy file (`*.safetensors`; several joined by `+` vote with their mean Q-values).
    #[arg(long)]
    pub policy: String,
    /// World, config and the camera backend (`--backend airsim
    /// --airsim-addr HOST:PORT`).
    #[command(flatten)]
    pub task: TaskArgs,
    /// Flights to fly; more than one only against `skyfollow serve`, whose
    /// world each flight resets (flight i uses seed + i).
    #[arg(long, default_value_t = 1)]
    pub episodes: usize,
    /// Seed of the first flight (`skyfollow serve` only).
    #[arg(long, default_value_t = 1000)]
    pub seed: u64,
    /// Lock-step with `skyfollow serve`: fly advances the served world in
    /// setpoint periods (`simContinueForTime`) and every timeout counts
    /// simulated seconds; exact and faster than real time. Without it the
    /// world and the autopilot run in real time, as with SITL.
    #[arg(long)]
    pub lockstep: bool,
    /// Print JSON (the summary, then one object per flight) instead of tables.
    #[arg(long)]
    pub json: bool,
}

/// Flies the flights, prints their numbers and how each ended; an error
/// when any ended in a failsafe (its cause named).
pub fn run(a: FlyArgs) -> anyhow::Result<()> {
    if a.episodes == 0 {
        bail!("--episodes 0: expected at least 1 flight");
    }
    let mut cfg = a.task.resolve_for_policy(&a.policy)?;
    if let Some(ap) = &a.autopilot {
        cfg.fly.autopilot = ap.clone();
    }
    cfg.fly
        .validate()
        .map_err(|e| anyhow::anyhow!("{e}").context("--autopilot / [fly]"))?;
    let backend = a.task.backend(&cfg)?;
    let Backend::AirSim { addr } = &backend else {
        bail!(
            "--backend {}: fly needs a camera backend it does not fly: --backend airsim \
             --airsim-addr HOST:PORT (AirSim beside the autopilot's SITL, or `skyfollow serve --mavlink`)",
            a.task.backend
        );
    };
    let camera_cfg = AirSimConfig {
        addr: addr.clone(),
        lock_step: a.lockstep,
        // A frame slower than this is stale anyway (fly.stale_after_s).
        call_timeout_s: cfg
            .airsim
            .call_timeout_s
            .min(cfg.fly.stale_after_s.max(0.5)),
        ..cfg.airsim.clone()
    };
    let camera = AirSimSim::connect(&camera_cfg).context("camera backend")?;
    if a.episodes > 1 && !camera.is_skyfollow_server() {
        bail!(
            "--episodes {}: more than one flight needs `skyfollow serve` (it resets its world); {addr} is another AirSim server",
            a.episodes
        );
    }
    if a.lockstep && !camera.is_skyfollow_server() {
        bail!("--lockstep: needs `skyfollow serve` (a real autopilot runs on its own clock); {addr} is another AirSim server");
    }
    let detector = build_detector(&cfg, &backend)?;
    let conn = wire::open(&a.mavlink).map_err(|e| anyhow::anyhow!("--mavlink: {e}"))?;
    let clock = if a.lockstep {
        FlightClock::lockstep()
    } else {
        FlightClock::real()
    };
    let f = &cfg.fly;
    let link = Link::start(
        conn,
        (f.system_id, f.component_id),
        (f.target_system, f.target_component),
        clock.clone(),
    );
    let flight = MavlinkFlight::new(camera, link, cfg.fly.clone(), clock, a.arm);
    let mut env = FollowEnv::new(flight, detector, cfg.task.clone())?;
    let mut policy = build_policy(&a.policy, &cfg, &env)?;
    let mut outcomes = Vec::new();
    for i in 0..a.episodes {
        let seed = a.seed.wrapping_add(i as u64);
        let o = fly_episode(&mut env, &mut *policy, seed);
        eprintln!(
            "fly: flight {} (seed {seed}): {} after {} steps, follow rate {:.3}",
            i + 1,
            end_name(&o.end),
            o.stats.length,
            o.stats.follow_rate()
        );
        let stop = matches!(o.end, FlightEnd::Failsafe(_)) && !a.lockstep && a.episodes > 1;
        outcomes.push(o);
        if stop {
            // In real time a failsafe leaves the vehicle to the autopilot.
            break;
        }
    }
    let stats: Vec<_> = outcomes.iter().map(|o| o.stats.clone()).collect();
    let summary = EvalSummary::from_episodes(policy.name(), a.seed, &stats);
    if a.json {
        let mut v = serde_json::to_value(&summary)?;
        v["world"] = serde_json::Value::String(cfg.world.clone());
        v["flights"] = outcomes
            .iter()
            .map(|o| {
                serde_json::json!({
                    "seed": o.stats.seed,
                    "end": end_name(&o.end),
                    "cause": match &o.end { FlightEnd::Failsafe(f) => f.to_string(), _ => String::new() },
                    "follow_rate": o.stats.follow_rate(),
                    "length": o.stats.length,
                })
            })
            .collect();
        println!("{}", serde_json::to_string(&v)?);
    } else {
        println!("{}", comparison_table(&cfg.world, &[summary]));
        for o in &outcomes {
            println!(
                "{:>12} {:>12} {:>8.3} {}",
                o.stats.seed,
                end_name(&o.end),
                o.stats.follow_rate(),
                match &o.end {
                    FlightEnd::Failsafe(f) => f.to_string(),
                    _ => String::new(),
                }
            );
        }
    }
    let failed: Vec<_> = outcomes
        .iter()
        .filter_map(|o| match &o.end {
            FlightEnd::Failsafe(f) => Some(f.to_string()),
            _ => None,
        })
        .collect();
    if let Some(first) = failed.first() {
        bail!(
            "{} of {} flights ended in a failsafe; the first: {first}",
            failed.len(),
            outcomes.len()
        );
    }
    Ok(())
}

/// A flight end's short name.
fn end_name(e: &FlightEnd) -> &'static str {
    match e {
        FlightEnd::Completed => "completed",
        FlightEnd::Collided => "collided",
        FlightEnd::Failsafe(_) => "failsafe",
    }
}
