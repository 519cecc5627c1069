//! `skyfollow detect`: run a detector on picture files, so a person can check
//! it on their own photos; and the glue of `skyfollow bench detect`.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use clap::Args;
use serde_json::{json, Value};
use skyfollow_detect::engine::EngineKind;
use skyfollow_detect::{bench, load_ssdlite, SsdliteConfig};
use skyfollow_sim::{Frame, Image};
use skyfollow_task::detector::{Detection, Detector};
use skyfollow_viz::{annotate, image_io};

/// Detectors that read simulator-only data, and what they need.
const SIMULATOR_ONLY: &[(&str, &str)] = &[
    ("ground-truth", "the simulator's segmentation image"),
    ("airsim-detections", "a running AirSim server"),
];

/// Where the SSDLite model comes from (shared by `detect` and `bench detect`).
#[derive(Args)]
pub struct ModelArgs {
    /// The model file [default: ssdlite/frozen_inference_graph.pb in the
    /// models directory for tract, ssdlite/ssdlite.onnx for onnxruntime].
    #[arg(long, value_name = "FILE")]
    model: Option<PathBuf>,
    /// The engine that runs it, tract or onnxruntime [default: `detect`
    /// tract when built, else onnxruntime; `bench detect --world` the
    /// configuration's `[detector.ssdlite] engine`].
    #[arg(long, value_name = "ENGINE")]
    engine: Option<EngineKind>,
    /// Models directory [default: $SKYFOLLOW_MODELS, else
    /// $XDG_CACHE_HOME/skyfollow/models, else ~/.cache/skyfollow/models].
    #[arg(long, value_name = "DIR")]
    models_dir: Option<PathBuf>,
}

/// Options of `skyfollow detect`.
#[derive(Args)]
pub struct DetectArgs {
    /// Detector to run. Picture files have only colour, so only `ssdlite`
    /// works on them.
    #[arg(long, default_value = "ssdlite")]
    detector: String,
    /// PNG or JPEG files.
    #[arg(required = true, value_name = "IMAGE")]
    images: Vec<PathBuf>,
    /// Write an annotated copy `<name>.detections.png` of each image here.
    #[arg(long, value_name = "DIR")]
    out_dir: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
    /// Lowest score reported [default: the configuration's, 0.3].
    #[arg(long, value_name = "SCORE")]
    score_threshold: Option<f32>,
    #[command(flatten)]
    model: ModelArgs,
}

/// The detector `name` for picture files.
fn image_detector(
    name: &str,
    model: &ModelArgs,
    score_threshold: Option<f32>,
) -> anyhow::Result<Box<dyn Detector + Send>> {
    if let Some((_, needs)) = SIMULATOR_ONLY.iter().find(|(n, _)| *n == name) {
        bail!("detector {name:?} needs {needs}, which picture files do not have; use --detector ssdlite");
    }
    if name != "ssdlite" {
        bail!("unknown detector {name:?}: expected ssdlite (for pictures), or ground-truth / airsim-detections (in the simulator)");
    }
    let mut config = SsdliteConfig {
        model: model.model.clone(),
        engine: model.engine.unwrap_or(EngineKind::built()),
        ..Default::default()
    };
    if let Some(t) = score_threshold {
        config.score_threshold = t;
    }
    Ok(load_ssdlite(&config, model.models_dir.as_deref())?)
}

/// `f32` to JSON without the noise digits of a widening cast (0.99, not
/// 0.9900000095367432).
fn num(x: f32) -> Value {
    x.to_string()
        .parse::<f64>()
        .map(Value::from)
        .unwrap_or(Value::Null)
}

fn detection_json(d: &Detection) -> Value {
    json!({"class": d.class, "score": num(d.score), "box": d.bbox.map(num)})
}

/// Where the annotated copy of `image` goes.
fn annotated_path(out_dir: &Path, image: &Path) -> PathBuf {
    let stem = image
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "image".into());
    out_dir.join(format!("{stem}.detections.png"))
}

/// Runs the detector on each picture and prints the boxes (text or JSON);
/// with `--out-dir`, also writes annotated copies.
pub fn run(args: DetectArgs) -> anyhow::Result<()> {
    if let Some(dir) = &args.out_dir {
        let mut seen = HashSet::new();
        for image in &args.images {
            let out = annotated_path(dir, image);
            if !seen.insert(out.clone()) {
                bail!(
                    "two images would both be written to {}; give them different names",
                    out.display()
                );
            }
        }
        std::fs::create_dir_all(dir)
            .with_context(|| format!("could not create --out-dir {}", dir.display()))?;
    }
    let mut detector = image_detector(&args.detector, &args.model, args.score_threshold)?;
    let mut results = Vec::new();
    for path in &args.images {
        let scene = image_io::load_rgb(path)?;
        let (width, height) = (scene.width, scene.height);
        let frame = Frame {
            scene: Some(scene),
            ..Default::default()
        };
        let detections = detector
            .detect(&frame)
            .with_context(|| format!("{} on {}", detector.name(), path.display()))?;
        if let Some(dir) = &args.out_dir {
            let mut scene = frame.scene.unwrap_or_default();
            annotate::draw_detections(&mut scene, &detections);
            let out = annotated_path(dir, path);
            image_io::save_png(&scene, &out)?;
            if !args.json {
                println!("wrote {}", out.display());
            }
        }
        if !args.json {
            println!(
                "{} ({width}x{height}): {} detection(s)",
                path.display(),
                detections.len()
            );
            for d in &detections {
                let [x0, y0, x1, y1] = d.bbox;
                println!(
                    "  {} {:.3} box [{x0:.3}, {y0:.3}, {x1:.3}, {y1:.3}]",
                    d.class, d.score
                );
            }
        }
        results.push(json!({
            "path": path.display().to_string(),
            "width": width,
            "height": height,
            "detections": detections.iter().map(detection_json).collect::<Vec<_>>(),
        }));
    }
    if args.json {
        println!("{}", json!({ "images": results }));
    }
    Ok(())
}

/// Options of `skyfollow bench detect`.
#[derive(Args)]
pub struct BenchDetectArgs {
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
    /// Timed frames per detector.
    #[arg(long, default_value_t = 30)]
    frames: usize,
    /// Untimed frames first (tract plans and caches warm up).
    #[arg(long, default_value_t = 3)]
    warmup: usize,
    /// A PNG/JPEG to run on [default: a generated test card].
    #[arg(long, value_name = "FILE")]
    image: Option<PathBuf>,
    /// Test card width.
    #[arg(long, default_value_t = 640)]
    width: usize,
    /// Test card height.
    #[arg(long, default_value_t = 480)]
    height: usize,
    #[command(flatten)]
    model: ModelArgs,
    /// With `--world`: measure quality instead, on simulator frames (the
    /// config's detector, `--detector` overriding it; default ssdlite).
    #[command(flatten)]
    task: super::common::TaskArgs,
    #[command(flatten)]
    quality: super::bench_detect::QualityArgs,
    #[command(flatten)]
    placed: super::bench_placed::PlacedArgs,
}

/// `ground-truth` on a frame of the embedded hallway (takeoff, person in
/// view) at the bench's size: the detector reads the Segmentation image, so
/// the picture itself cannot feed it.
fn ground_truth_timing(args: &BenchDetectArgs) -> anyhow::Result<bench::DetectorTiming> {
    use skyfollow_sim::{EmbeddedSim, ImageType, SimConfig, Simulator};
    use skyfollow_task::{GroundTruthConfig, GroundTruthDetector};
    let config = SimConfig {
        width: args.width,
        height: args.height,
        ..Default::default()
    };
    let mut sim = EmbeddedSim::load("hallway", config)?;
    sim.reset(0)?;
    sim.takeoff()?;
    let frame = sim.capture(&[ImageType::Segmentation])?;
    let mut det = GroundTruthDetector::new(GroundTruthConfig::default())?;
    Ok(bench::time_detector(
        &mut det,
        &frame,
        args.warmup,
        args.frames,
    )?)
}

/// `skyfollow bench detect`: per-frame latency of every detector this build
/// can run (`ssdlite` on the picture, `ground-truth` on a simulator frame of
/// the same size); the others are listed with the reason.
pub fn bench(args: BenchDetectArgs) -> anyhow::Result<()> {
    if args.frames == 0 {
        bail!("--frames 0: expected at least 1");
    }
    if args.task.world.is_some() {
        let mut task = args.task.clone();
        task.detector.get_or_insert_with(|| "ssdlite".into());
        let mut cfg = task.resolve()?;
        if task.backend(&cfg)? != skyfollow_train::setup::Backend::Embedded {
            bail!("bench detect --world measures on the embedded simulator: drop --backend");
        }
        let ssdlite = &mut cfg.detector.ssdlite;
        if let Some(engine) = args.model.engine {
            ssdlite.engine = engine;
        }
        if let Some(model) = &args.model.model {
            ssdlite.model = Some(model.clone());
        } else if let Some(dir) = &args.model.models_dir {
            let path =
                skyfollow_detect::models::model_path(&skyfollow_detect::models::SSDLITE, Some(dir));
            ssdlite.model = Some(path.with_file_name(ssdlite.engine.file_name()));
        }
        if args.placed.placed {
            return super::bench_placed::run(
                cfg,
                &args.placed,
                args.quality.seed,
                args.quality.frames_dir.as_ref(),
                args.json,
            );
        }
        // The flown frames draw the figure `--figure` names (default full).
        cfg.sim.figure = args.placed.style()?;
        return super::bench_detect::run(cfg, &args.quality, args.frames, args.json);
    }
    let (scene, source): (Image<u8>, String) = match &args.image {
        Some(path) => (image_io::load_rgb(path)?, path.display().to_string()),
        None => {
            if args.width == 0 || args.height == 0 {
                bail!(
                    "--width {} --height {}: expected positive sizes",
                    args.width,
                    args.height
                );
            }
            (
                bench::test_card(args.width, args.height),
                "test-card".into(),
            )
        }
    };
    let (width, height) = (scene.width, scene.height);
    let frame = Frame {
        scene: Some(scene),
        ..Default::default()
    };
    let mut timings = Vec::new();
    let mut skipped = Vec::new();
    match image_detector("ssdlite", &args.model, None) {
        Ok(mut d) => timings.push(bench::time_detector(
            d.as_mut(),
            &frame,
            args.warmup,
            args.frames,
        )?),
        Err(e) => skipped.push(json!({"detector": "ssdlite", "reason": format!("{e:#}")})),
    }
    timings.push(ground_truth_timing(&args)?);
    if args.json {
        println!(
            "{}",
            json!({
                "bench": "detect",
                "input": {"source": source, "width": width, "height": height},
                "warmup": args.warmup,
                "results": timings,
                "skipped": skipped,
            })
        );
    } else {
        println!(
            "bench detect on {source} ({width}x{height}), {} frames after {} warm-up",
            args.frames, args.warmup
        );
        for t in &timings {
            println!(
                "  {:<18} mean {:.2} ms  median {:.2} ms  p95 {:.2} ms  ({:.1} frames/s)",
                t.detector, t.mean_ms, t.median_ms, t.p95_ms, t.frames_per_s
            );
        }
        for s in &skipped {
            println!(
                "  skipped {}: {}",
                s["detector"].as_str().unwrap_or("?"),
                s["reason"].as_str().unwrap_or("?")
            );
        }
    }
    Ok(())
}
