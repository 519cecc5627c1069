//! `skyfollow bench detect --world W`: a detector's recall, precision and
//! IoU against the ground-truth boxes of the same simulator frames, by
//! distance band, and its latency. The frames come from followed
//! trajectories: a policy (the servo by default) flies the follow task on
//! ground-truth detections, and every `--stride`-th frame (the spawn frame
//! included) is also given to the detector under test.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};
use clap::Args;
use serde_json::json;
use skyfollow_detect::quality::{FrameTruth, Tally};
use skyfollow_sim::{Frame, ImageType};
use skyfollow_task::detector::{DetectError, Detection, Detector};
use skyfollow_task::{FollowEnv, GroundTruthConfig, GroundTruthDetector, StepInfo};
use skyfollow_train::setup::{build_detector, build_sim, Backend};
use skyfollow_train::RunConfig;
use skyfollow_viz::{annotate, image_io};

/// Options of the quality measurement (with `--world`).
#[derive(Args, Clone, Debug)]
pub struct QualityArgs {
    /// Policy that flies the trajectories (on ground-truth detections):
    /// `servo`, `random` or a `.safetensors` policy.
    #[arg(long, default_value = "servo")]
    pub policy: String,
    /// Seed of the first episode (episode i uses seed + i).
    #[arg(long, default_value_t = 1000)]
    pub seed: u64,
    /// Steps between measured frames.
    #[arg(long, default_value_t = 5)]
    pub stride: usize,
    /// At most this many measured frames per episode, then the next episode.
    #[arg(long, default_value_t = 25)]
    pub episode_frames: usize,
    /// Distance band edges, metres, increasing.
    #[arg(long, value_delimiter = ',', default_value = "4,8")]
    pub bands: Vec<f32>,
    /// The summary band: frames with the person nearer than this, metres.
    #[arg(long, default_value_t = 8.0)]
    pub within: f32,
    /// Write each measured frame's Scene image here with the ground-truth
    /// box (blue) and the detector's (green).
    #[arg(long, value_name = "DIR")]
    pub frames_dir: Option<PathBuf>,
}

/// Ground truth that also asks for the Scene image, so the frames the
/// flown policy sees carry the picture the measured detector reads.
struct TruthWithScene(GroundTruthDetector);

impl Detector for TruthWithScene {
    fn name(&self) -> &str {
        "ground-truth"
    }
    fn required_images(&self) -> &[ImageType] {
        &[ImageType::Segmentation, ImageType::Scene]
    }
    fn detect(&mut self, frame: &Frame) -> Result<Vec<Detection>, DetectError> {
        self.0.detect(frame)
    }
    fn reset(&mut self, seed: u64) {
        self.0.reset(seed)
    }
}

/// Blue, apart from the detector's green.
const TRUTH_COLOUR: [u8; 3] = [40, 120, 255];

/// Runs the measurement for `cfg` (its `detector.kind` is the detector
/// measured) and prints the result.
pub fn run(cfg: RunConfig, q: &QualityArgs, frames: usize, json_out: bool) -> anyhow::Result<()> {
    if frames == 0 || q.stride == 0 || q.episode_frames == 0 {
        bail!(
            "--frames {frames} --stride {} --episode-frames {}: expected each at least 1",
            q.stride,
            q.episode_frames
        );
    }
    // partial_cmp so that a NaN edge is refused too.
    use std::cmp::Ordering::{Greater, Less};
    if q.bands
        .windows(2)
        .any(|w| w[0].partial_cmp(&w[1]) != Some(Less))
        || q.bands.iter().any(|b| b.partial_cmp(&0.0) != Some(Greater))
    {
        bail!(
            "--bands {:?}: expected increasing positive distances",
            q.bands
        );
    }
    if cfg.detector.kind == "ground-truth" {
        bail!(
            "--detector ground-truth is the reference itself: measure ssdlite (the default here)"
        );
    }
    let backend = Backend::Embedded;
    let detector = build_detector(&cfg, &backend)?;
    let image_size = cfg.detector.image_size(cfg.sim.width, cfg.sim.height);
    // The reference reads a segmentation image of the same size as the
    // measured detector's Scene image: the same frame, pixel for pixel.
    let sim = build_sim(&cfg, &backend)?;
    // The reference is the noise-free segmentation box (a config's noise
    // model or profile, meant for training, would score the detector
    // against a truth that misses and jitters); only `min_pixels` is kept.
    let truth = GroundTruthDetector::new(GroundTruthConfig {
        min_pixels: cfg.detector.ground_truth.min_pixels,
        ..GroundTruthConfig::default()
    })?;
    let detector_kind = cfg.detector.kind.clone();
    let truth: skyfollow_train::setup::DynDetector = Box::new(TruthWithScene(truth));
    let mut env = FollowEnv::new(sim, truth, cfg.task.clone())?;
    let mut policy = skyfollow_train::policies::build_policy(&q.policy, &cfg, &env)?;
    if let Some(dir) = &q.frames_dir {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }

    let mut m = Measure {
        detector,
        tally: Tally::new(&q.bands, 0.5, q.within),
        times: Vec::with_capacity(frames),
        frames_dir: q.frames_dir.clone(),
    };
    // A warm-up frame for tract's plan, untimed and unscored.
    env.reset(q.seed)?;
    m.detector.detect(env.last_frame())?;
    let mut episodes = 0u64;
    'episodes: while m.times.len() < frames {
        let seed = q.seed + episodes;
        episodes += 1;
        let (mut obs, mut info) = env.reset(seed)?;
        policy.reset(seed);
        let mut taken = 0;
        loop {
            if info.step % q.stride == 0 {
                m.frame(env.last_frame(), &info, seed)?;
                taken += 1;
                if m.times.len() >= frames {
                    break 'episodes;
                }
                if taken >= q.episode_frames {
                    break;
                }
            }
            let step = env.step(policy.act(&obs, &info))?;
            (obs, info) = (step.obs, step.info);
            if step.terminated || step.truncated {
                break;
            }
        }
    }
    let (tally, times) = (m.tally, m.times);

    let mut sorted = times.clone();
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len();
    let q_ms = |p: f64| sorted[((n - 1) as f64 * p).round() as usize];
    let mean_ms = sorted.iter().sum::<f64>() / n as f64;
    let result = json!({
        "bench": "detect-quality",
        "world": cfg.world,
        "detector": detector_kind,
        "policy": q.policy,
        "image": {"width": image_size.0, "height": image_size.1},
        "score_threshold": cfg.detector.ssdlite.score_threshold,
        "min_iou": 0.5,
        "frames": n,
        "episodes": episodes,
        "first_seed": q.seed,
        "stride": q.stride,
        "within": tally.within_band(),
        "all": tally.all(),
        "bands": tally.bands(),
        "latency_ms": {"mean": mean_ms, "median": q_ms(0.5), "p95": q_ms(0.95),
                       "min": sorted[0], "max": sorted[n - 1]},
        "threads": std::env::var("RAYON_NUM_THREADS").ok(),
    });
    if json_out {
        println!("{result}");
    } else {
        println!(
            "{} on {} ({}x{}), {} frames from {} episodes flown by {}; match at IoU >= 0.5",
            detector_kind, cfg.world, image_size.0, image_size.1, n, episodes, q.policy
        );
        let rate = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.3}"));
        let bands = tally
            .bands()
            .iter()
            .chain([tally.within_band(), tally.all()]);
        println!(
            "  {:<12} {:>6} {:>7} {:>4} {:>4} {:>7} {:>9} {:>8} {:>6} {:>7}",
            "band",
            "frames",
            "persons",
            "tp",
            "fp",
            "recall",
            "precision",
            "mean_iou",
            "jitter",
            "fp_rate"
        );
        for b in bands {
            println!(
                "  {:<12} {:>6} {:>7} {:>4} {:>4} {:>7} {:>9} {:>8} {:>6} {:>7}",
                b.band,
                b.frames,
                b.persons,
                b.true_positives,
                b.false_positives,
                rate(b.recall),
                rate(b.precision),
                rate(b.mean_iou),
                rate(b.jitter),
                rate(b.false_positive_rate)
            );
        }
        println!(
            "  latency: mean {mean_ms:.1} ms, median {:.1} ms, p95 {:.1} ms",
            q_ms(0.5),
            q_ms(0.95)
        );
    }
    Ok(())
}

/// The detector under test, its scores and timings.
struct Measure {
    detector: skyfollow_train::setup::DynDetector,
    tally: Tally,
    times: Vec<f64>,
    frames_dir: Option<PathBuf>,
}

impl Measure {
    /// Times the detector on `frame` and scores it against the ground
    /// truth in `info` (episode `seed`).
    fn frame(&mut self, frame: &Frame, info: &StepInfo, seed: u64) -> anyhow::Result<()> {
        let start = Instant::now();
        let found = self.detector.detect(frame)?;
        self.times.push(start.elapsed().as_secs_f64() * 1e3);
        let truth = FrameTruth {
            distance: info.person_distance.unwrap_or(f32::INFINITY),
            truth: info.detection.as_ref().map(|d| d.bbox),
        };
        let m = self.tally.add(&truth, &found);
        if let Some(dir) = &self.frames_dir {
            let outcome = match (m.person, m.iou.is_some()) {
                (true, true) => "hit",
                (true, false) => "miss",
                (false, _) => "none",
            };
            let name = format!(
                "{:04}-seed{seed}-step{}-{:.1}m-{outcome}-fp{}.png",
                self.times.len() - 1,
                info.step,
                truth.distance,
                m.false_positives
            );
            save_frame(frame, info.detection.as_slice(), &found, &dir.join(name))?;
        }
        Ok(())
    }
}

/// The frame's Scene image with both sets of boxes, as a PNG.
fn save_frame(
    frame: &Frame,
    truth: &[Detection],
    found: &[Detection],
    path: &Path,
) -> anyhow::Result<()> {
    let Some(scene) = &frame.scene else {
        return Ok(());
    };
    let mut img = scene.clone();
    annotate::draw_detections_in(&mut img, truth, TRUTH_COLOUR);
    annotate::draw_detections(&mut img, found);
    image_io::save_png(&img, path)?;
    Ok(())
}
