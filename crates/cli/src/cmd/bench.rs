//! `skyfollow bench ...`: benchmarks printing one JSON object with `--json`
//! (a human-readable line otherwise). Shared plumbing: [`Timer`] and
//! [`report`]; each benchmark is a variant of [`BenchCommand`].

use anyhow::bail;
use clap::{Args, Subcommand};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{json, Value};
use skyfollow_sim::camera::raycast::SimdPath;
use skyfollow_sim::{EmbeddedSim, ImageType, SimConfig, Simulator, VelocityCommand};
use std::time::Instant;

/// The benchmarks of `skyfollow bench`, one subcommand each.
// Parsed once per process: the variants' sizes do not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Subcommand)]
pub enum BenchCommand {
    /// Simulator steps per second: apply one 0.25 s command at the physics
    /// rate, then capture DepthPerspective and Segmentation.
    Sim(SimBench),
    /// Follow-task steps per second through the AirSim backend against
    /// `skyfollow serve` on loopback, and in process, on the same world.
    Airsim(super::bench_airsim::AirsimBench),
    /// D3QN training: updates/s for one batch update and batch-1 action latency.
    Train(super::bench_train::TrainArgs),
    /// Per-frame latency of each detector this build can run; with
    /// `--world W`, a detector's recall, precision and IoU against ground
    /// truth on followed trajectories, by distance band.
    Detect(super::detect::BenchDetectArgs),
}

/// Runs the chosen benchmark.
pub fn run(command: BenchCommand) -> anyhow::Result<()> {
    match command {
        BenchCommand::Sim(b) => bench_sim(b),
        BenchCommand::Airsim(b) => super::bench_airsim::run(b),
        BenchCommand::Train(a) => super::bench_train::run(a),
        BenchCommand::Detect(a) => super::detect::bench(a),
    }
}

/// Wall-clock timing of a measured section.
pub struct Timer(Instant);

impl Timer {
    /// Starts timing now.
    pub fn start() -> Self {
        Timer(Instant::now())
    }
    /// Seconds since [`Timer::start`].
    pub fn seconds(&self) -> f64 {
        self.0.elapsed().as_secs_f64()
    }
}

/// Prints a benchmark's result: the JSON object with `--json`, else one
/// `key=value` line.
pub fn report(json: bool, result: &Value) {
    if json {
        println!("{result}");
    } else if let Value::Object(m) = result {
        let parts: Vec<String> = m.iter().map(|(k, v)| format!("{k}={v}")).collect();
        println!("{}", parts.join(" "));
    }
}

/// Options of `skyfollow bench sim`.
#[derive(Args)]
pub struct SimBench {
    /// A built-in world or a world file.
    #[arg(long, default_value = "hallway")]
    pub world: String,
    /// Camera width in pixels.
    #[arg(long, default_value_t = 84)]
    pub width: usize,
    /// Camera height in pixels.
    #[arg(long, default_value_t = 84)]
    pub height: usize,
    /// Measured steps (after 200 warm-up steps).
    #[arg(long, default_value_t = 20_000)]
    pub steps: u64,
    /// Ray-caster SIMD path: auto, avx512, avx2 or baseline.
    #[arg(long, default_value = "auto")]
    pub simd: String,
    /// Control period: how long each command is held, seconds.
    #[arg(long, default_value_t = 0.25)]
    pub period: f32,
    /// How the person is drawn: capsules (the default, as `sim.figure`'s),
    /// shape, gait, shading or full.
    #[arg(long, default_value = "capsules")]
    pub figure: String,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// The follow task's default action table (forward, vertical, yaw rate deg/s).
const ACTIONS: [(f32, f32, f32); 8] = [
    (1.0, 0.0, 0.0),
    (2.0, 0.0, 0.0),
    (1.0, 0.0, -30.0),
    (1.0, 0.0, 30.0),
    (0.25, 0.0, -60.0),
    (0.25, 0.0, 60.0),
    (1.0, -0.5, 0.0),
    (1.0, 0.5, 0.0),
];

fn bench_sim(b: SimBench) -> anyhow::Result<()> {
    if b.steps == 0 {
        bail!("--steps 0: expected at least 1 step");
    }
    if !(b.period.is_finite() && b.period > 0.0) {
        bail!(
            "--period {}: expected a positive number of seconds",
            b.period
        );
    }
    let config = SimConfig {
        width: b.width,
        height: b.height,
        ..SimConfig::default()
    };
    let mut sim = EmbeddedSim::load(&b.world, config)?;
    let Some(style) = skyfollow_sim::figure::FigureStyle::from_name(&b.figure) else {
        bail!(
            "--figure {}: expected capsules, shape, gait, shading or full",
            b.figure
        );
    };
    sim.set_figure_style(style);
    if b.simd != "auto" {
        let Some(path) = SimdPath::from_name(&b.simd) else {
            bail!("--simd {}: expected auto, avx512, avx2 or baseline", b.simd);
        };
        if !SimdPath::available().contains(&path) {
            bail!(
                "--simd {}: this CPU does not support it (available: {:?})",
                b.simd,
                SimdPath::available()
            );
        }
        sim.set_simd_path(path);
    }
    let images = [ImageType::DepthPerspective, ImageType::Segmentation];
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut episode = 0u64;
    let mut episodes = 1u64;
    sim.reset(episode)?;
    sim.takeoff()?;
    let mut step = |sim: &mut EmbeddedSim, rng: &mut ChaCha8Rng| -> anyhow::Result<()> {
        let (f, v, y) = ACTIONS[rng.gen_range(0..ACTIONS.len())];
        sim.apply(
            VelocityCommand {
                forward: f,
                vertical: v,
                yaw_rate: y.to_radians(),
            },
            b.period,
        )?;
        let frame = sim.capture(&images)?;
        // A random policy crashes often: start a new episode, as training does.
        if frame.collision.has_collided {
            episode += 1;
            episodes += 1;
            sim.reset(episode)?;
            sim.takeoff()?;
        }
        Ok(())
    };
    for _ in 0..200 {
        step(&mut sim, &mut rng)?;
    }
    let timer = Timer::start();
    for _ in 0..b.steps {
        step(&mut sim, &mut rng)?;
    }
    let seconds = timer.seconds();
    report(
        b.json,
        &json!({
            "bench": "sim",
            "world": sim.world().name,
            "width": b.width,
            "height": b.height,
            "steps": b.steps,
            "seconds": seconds,
            "steps_per_sec": b.steps as f64 / seconds,
            "simd": sim.simd_path().name(),
            "figure": style.name(),
            "physics_hz": sim.config().physics_hz,
            "period_s": b.period,
            "images": ["DepthPerspective", "Segmentation"],
            "episodes": episodes,
            "threads": 1,
        }),
    );
    Ok(())
}
