//! `skyfollow bench detect --world W --placed`: a detector's recall per
//! distance band and facing (front, side, back) on frames with the drone
//! placed around the walking person, and its false positives on frames
//! looking away from them (docs/detectors.md, "The figure's ladder").
//!
//! Each frame: `reset(seed)` (the person at a seeded point of the route),
//! the person walks a seeded 0 to 8 s, then the drone is put at a seeded
//! distance within the band and a bearing within the facing's sector,
//! 1.2 to 2.2 m up, looking at the person, where the floor plan lets it
//! stand and see them (else the next draw). The ground-truth box is the
//! segmentation's, from the same frame.

use anyhow::{bail, Context};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{json, Value};
use skyfollow_detect::quality::{match_frame, wilson, BandScore, FrameMatch};
use skyfollow_sim::figure::FigureStyle;
use skyfollow_sim::{EmbeddedSim, Frame, ImageType, Pose, Simulator};
use skyfollow_task::detector::Detector;
use skyfollow_task::{GroundTruthConfig, GroundTruthDetector};
use skyfollow_train::setup::{build_detector, world_source, Backend};
use skyfollow_train::RunConfig;
use std::path::PathBuf;
use std::time::Instant;

/// The facings: bearing of the drone from the person's heading, radians
/// (centre, half-width; `side` takes either side).
const FACINGS: [(&str, f32, f32); 3] = [
    ("front", 0.0, 0.5236),
    ("side", 1.5708, 0.5236),
    ("back", std::f32::consts::PI, 0.5236),
];

/// One cell's scores, and the draws it skipped.
#[derive(Default, Clone)]
struct Cell {
    score: BandScore,
    /// Draws that found no clear place, or whose frame showed no person.
    skipped: usize,
}

impl Cell {
    fn add(&mut self, m: &FrameMatch) {
        self.score.add(m);
    }
    fn merge(&mut self, o: &Cell) {
        self.score.merge(&o.score);
        self.skipped += o.skipped;
    }
    fn frames(&self) -> usize {
        self.score.frames
    }
    fn json(&self, band: &str, facing: &str) -> Value {
        let s = &self.score;
        json!({
            "band": band,
            "facing": facing,
            "frames": s.frames,
            "persons": s.persons,
            "true_positives": s.true_positives,
            "false_positives": s.false_positives,
            "recall": s.recall,
            "recall_wilson95": s.recall_wilson95().map(|(a, b)| [a, b]),
            "precision": s.precision,
            "mean_iou": s.mean_iou,
            "skipped": self.skipped,
        })
    }
}

/// Options of the placed measurement.
#[derive(clap::Args, Clone, Debug)]
pub struct PlacedArgs {
    /// Place the drone around the person (per band and facing) instead of
    /// flying the servo.
    #[arg(long)]
    pub placed: bool,
    /// With `--placed`: frames per band and facing.
    #[arg(long, default_value_t = 200)]
    pub cell_frames: usize,
    /// With `--placed`: band edges, metres (`1,2,4,6,8`: 1-2, 2-4, 4-6, 6-8 m).
    #[arg(long, value_delimiter = ',', default_value = "1,2,4,6,8")]
    pub placed_bands: Vec<f32>,
    /// With `--placed`: frames looking away from the person (false positives).
    #[arg(long, default_value_t = 200)]
    pub empty_frames: usize,
    /// How the embedded simulator draws the person: capsules (before issue
    /// 27), shape, gait, shading or full (the default).
    #[arg(long, default_value = "full")]
    pub figure: String,
}

impl PlacedArgs {
    pub fn style(&self) -> anyhow::Result<FigureStyle> {
        FigureStyle::from_name(&self.figure).with_context(|| {
            format!(
                "--figure {}: expected one of {:?}",
                self.figure,
                FigureStyle::ALL.map(|s| s.name())
            )
        })
    }
}

/// Draws a drone pose for the person in `sim`: `None` when the floor plan
/// gives none (outside the room, in a box, no line of sight).
fn place(sim: &EmbeddedSim, rng: &mut ChaCha8Rng, band: (f32, f32), facing: usize) -> Option<Pose> {
    let p = sim.person_pose();
    let (_, centre, half) = FACINGS[facing];
    let mut bearing = centre + rng.gen_range(-half..=half);
    if facing == 1 && rng.gen_bool(0.5) {
        bearing = -bearing;
    }
    let dist = rng.gen_range(band.0..band.1);
    let alt = rng.gen_range(1.2f32..2.2);
    let person = p.position.truncate();
    let (sin, cos) = (p.yaw + bearing).sin_cos();
    let mut xy = person;
    xy.x += cos * dist;
    xy.y += sin * dist;
    let w = sim.world();
    let margin = 0.3;
    if xy.x < margin || xy.y < margin || xy.x > w.size.x - margin || xy.y > w.size.y - margin {
        return None;
    }
    if alt > w.size.z - 0.3 || w.ground_height(xy.x, xy.y) != 0.0 {
        return None;
    }
    if w.blocked(xy, xy, margin, alt + margin).is_some() {
        return None;
    }
    // Nothing on the floor plan between the drone and the person.
    let to = person - xy;
    let near = person - to.normalize_or_zero() * 0.35;
    if to.length() > 0.5 && w.blocked(xy, near, 0.02, 2.0).is_some() {
        return None;
    }
    Some(Pose {
        position: xy.extend(-alt),
        yaw: to.y.atan2(to.x),
        ..Pose::default()
    })
}

fn hash(a: u64, b: u64, c: u64) -> u64 {
    let mut x = a ^ b.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ c.wrapping_mul(0xc2b2_ae3d_27d4_eb4f);
    x ^= x >> 31;
    x = x.wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x ^ (x >> 29)
}

/// Runs the placed measurement for `cfg`'s world and detector.
pub fn run(
    cfg: RunConfig,
    a: &PlacedArgs,
    first_seed: u64,
    frames_dir: Option<&PathBuf>,
    json_out: bool,
) -> anyhow::Result<()> {
    let style = a.style()?;
    if a.cell_frames == 0 {
        bail!("--cell-frames 0: expected at least 1");
    }
    if a.placed_bands.len() < 2 || a.placed_bands.windows(2).any(|w| w[0] >= w[1]) {
        bail!(
            "--placed-bands {:?}: expected 2 or more increasing distances",
            a.placed_bands
        );
    }
    let mut detector = build_detector(&cfg, &Backend::Embedded)?;
    let mut sim = EmbeddedSim::from_source(world_source(&cfg)?, cfg.sim.clone())?;
    let size = cfg.detector.image_size(cfg.sim.width, cfg.sim.height);
    sim.set_image_size(Some(size))?;
    sim.set_figure_style(style);
    let mut truth = GroundTruthDetector::new(GroundTruthConfig {
        min_pixels: cfg.detector.ground_truth.min_pixels,
        ..GroundTruthConfig::default()
    })?;
    if let Some(dir) = frames_dir {
        std::fs::create_dir_all(dir)?;
    }
    let images = [ImageType::Segmentation, ImageType::Scene];
    let (mut render_ms, mut detect_ms) = (Vec::new(), Vec::new());
    let mut shoot = |sim: &mut EmbeddedSim,
                     detector: &mut skyfollow_train::setup::DynDetector,
                     pose: Pose,
                     name: Option<String>|
     -> anyhow::Result<(Frame, FrameMatch)> {
        sim.set_drone_pose(pose);
        let t0 = Instant::now();
        let frame = sim.capture(&images)?;
        render_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        let gt = truth.detect(&frame)?.first().map(|d| d.bbox);
        let t1 = Instant::now();
        let found = detector.detect(&frame)?;
        detect_ms.push(t1.elapsed().as_secs_f64() * 1e3);
        let m = match_frame(gt, &found, 0.5);
        if let (Some(dir), Some(name), Some(scene)) = (frames_dir, name, &frame.scene) {
            let mut img = scene.clone();
            let gt: Vec<_> = truth.detect(&frame)?;
            skyfollow_viz::annotate::draw_detections_in(&mut img, &gt, [40, 120, 255]);
            skyfollow_viz::annotate::draw_detections(&mut img, &found);
            let hit = if m.iou.is_some() { "hit" } else { "miss" };
            skyfollow_viz::image_io::save_png(&img, &dir.join(format!("{name}-{hit}.png")))?;
        }
        Ok((frame, m))
    };
    // Warm-up (tract's plan), unscored.
    sim.reset(first_seed)?;
    sim.takeoff()?;
    detector.detect(&sim.capture(&images)?)?;

    let bands: Vec<(f32, f32)> = a.placed_bands.windows(2).map(|w| (w[0], w[1])).collect();
    let band_name = |b: (f32, f32)| format!("{}-{}m", b.0, b.1);
    let mut cells = vec![vec![Cell::default(); FACINGS.len()]; bands.len()];
    let draw = |sim: &mut EmbeddedSim,
                seed: u64,
                band: (f32, f32),
                facing: usize|
     -> anyhow::Result<Option<Pose>> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for _ in 0..64 {
            sim.reset(rng.gen())?;
            sim.step_physics(rng.gen_range(0.0..8.0));
            if let Some(p) = place(sim, &mut rng, band, facing) {
                return Ok(Some(p));
            }
        }
        Ok(None)
    };
    let started = Instant::now();
    for (b, &band) in bands.iter().enumerate() {
        for f in 0..FACINGS.len() {
            let mut n = 0u64;
            let cell = &mut cells[b][f];
            while cell.frames() < a.cell_frames {
                let seed = hash(first_seed, (b * 8 + f) as u64, n);
                n += 1;
                if n > 20 * a.cell_frames as u64 {
                    break;
                }
                let Some(pose) = draw(&mut sim, seed, band, f)? else {
                    cell.skipped += 1;
                    continue;
                };
                let name = (cell.frames() < 4)
                    .then(|| format!("{}-{}-{}", band_name(band), FACINGS[f].0, cell.frames()));
                let (_, m) = shoot(&mut sim, &mut detector, pose, name)?;
                if !m.person {
                    // Hidden (an obstacle the floor plan test missed): not a cell frame.
                    cell.skipped += 1;
                    continue;
                }
                cell.add(&m);
            }
        }
    }
    // Looking away: every person box is a false positive.
    let mut empty = Cell::default();
    let mut n = 0u64;
    while empty.frames() < a.empty_frames && n < 20 * a.empty_frames.max(1) as u64 {
        let seed = hash(first_seed ^ 0xe3, 99, n);
        n += 1;
        let band = bands[(n as usize) % bands.len()];
        let Some(mut pose) = draw(&mut sim, seed, band, (n as usize) % FACINGS.len())? else {
            empty.skipped += 1;
            continue;
        };
        pose.yaw += std::f32::consts::PI;
        let name = (empty.frames() < 4).then(|| format!("empty-{}", empty.frames()));
        let (_, m) = shoot(&mut sim, &mut detector, pose, name)?;
        if m.person {
            empty.skipped += 1;
            continue;
        }
        empty.add(&m);
    }
    let seconds = started.elapsed().as_secs_f64();

    let mut rows = Vec::new();
    let mut by_band = vec![Cell::default(); bands.len()];
    let mut by_facing = vec![Cell::default(); FACINGS.len()];
    let mut within = Cell::default();
    for (b, row) in cells.iter().enumerate() {
        for (f, c) in row.iter().enumerate() {
            rows.push(c.json(&band_name(bands[b]), FACINGS[f].0));
            by_band[b].merge(c);
            by_facing[f].merge(c);
            within.merge(c);
        }
    }
    let stats = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        let n = v.len().max(1);
        json!({"median": v.get(n / 2), "mean": v.iter().sum::<f64>() / n as f64})
    };
    // Precision within the bands counts the empty frames' boxes too.
    let (tp, fp) = (
        within.score.true_positives,
        within.score.false_positives + empty.score.false_positives,
    );
    let empty_with_box = empty.score.empty_with_box();
    let result = json!({
        "bench": "detect-placed",
        "world": cfg.world,
        "detector": cfg.detector.kind,
        "figure": style.name(),
        "image": {"width": size.0, "height": size.1},
        "score_threshold": cfg.detector.ssdlite.score_threshold,
        "min_iou": 0.5,
        "first_seed": first_seed,
        "cells": rows,
        "bands": by_band.iter().zip(&bands).map(|(c, &b)| c.json(&band_name(b), "all")).collect::<Vec<_>>(),
        "facings": by_facing.iter().zip(FACINGS).map(|(c, f)| c.json("all", f.0)).collect::<Vec<_>>(),
        "within": within.json(&band_name((bands[0].0, bands[bands.len() - 1].1)), "all"),
        "empty": {"frames": empty.frames(), "frames_with_box": empty_with_box,
                  "false_positives": empty.score.false_positives,
                  "rate_wilson95": wilson(empty_with_box, empty.frames()).map(|(a, b)| [a, b])},
        "precision_with_empty": (tp + fp > 0).then(|| tp as f64 / (tp + fp) as f64),
        "render_ms": stats(&mut render_ms),
        "detect_ms": stats(&mut detect_ms),
        "seconds": seconds,
    });
    if json_out {
        println!("{result}");
    } else {
        println!("{}", serde_json::to_string_pretty(&result)?);
    }
    Ok(())
}
