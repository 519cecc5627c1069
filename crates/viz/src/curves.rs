//! Learning curves, the article's Figure 9: cumulative reward per episode
//! against environment steps, one line per strategy (its mean over seeds)
//! with a translucent confidence band, a legend, and labelled axes.
//!
//! The input is plain data ([`CurvePlot`], [`Series`]) so the training crate
//! computes the statistics (smoothing, bootstrap) and this module only draws.
//! The same drawing goes to a PNG (for a quick look) and an SVG (for docs).

use crate::text::register_plot_fonts;
use image::RgbImage;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::{Path, PathBuf};

/// One line of the plot: a strategy's mean curve and its band.
///
/// All four vectors have one value per point; a NaN in `mean` (or in `lo` or
/// `hi`) means "no data yet" there, and the line (or band) breaks around it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Series {
    /// Shown in the legend, e.g. `"convergence"`.
    pub label: String,
    /// Environment steps of each point, non-decreasing.
    pub steps: Vec<u64>,
    pub mean: Vec<f64>,
    /// Lower edge of the band (e.g. 2.5% bootstrap quantile).
    pub lo: Vec<f64>,
    /// Upper edge of the band.
    pub hi: Vec<f64>,
}

/// What to plot and how to label it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CurvePlot {
    pub title: String,
    /// One line under the title saying how the curves were made, e.g.
    /// "5 seeds per strategy, mean and 95% bootstrap band, moving average
    /// over 20 episodes". Empty: no subtitle.
    pub subtitle: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
}

/// Why a plot could not be drawn or written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("nothing to plot: the plot has no series")]
    NoSeries,
    #[error("series {index} ({label:?}): {problem}")]
    BadSeries {
        index: usize,
        label: String,
        problem: String,
    },
    #[error("drawing the plot: {0}")]
    Draw(String),
    #[error("writing {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("encoding {path}: {source}")]
    Encode {
        path: PathBuf,
        source: image::ImageError,
    },
}

/// The files [`write_curves`] wrote.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CurveFiles {
    pub png: PathBuf,
    pub svg: PathBuf,
}

/// Pixel size of the written plots.
pub const CURVE_SIZE: (u32, u32) = (1000, 640);

/// Line colours, in series order (Tableau 10: distinct, colour-blind aware).
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

impl CurvePlot {
    /// Checks every series: equal lengths, non-decreasing steps, finite or
    /// NaN values only, `lo <= hi` where both are known, a non-empty label.
    pub fn validate(&self) -> Result<(), PlotError> {
        if self.series.is_empty() {
            return Err(PlotError::NoSeries);
        }
        for (index, s) in self.series.iter().enumerate() {
            let bad = |problem: String| PlotError::BadSeries {
                index,
                label: s.label.clone(),
                problem,
            };
            if s.label.trim().is_empty() {
                return Err(bad("the label is empty".into()));
            }
            let n = s.steps.len();
            for (name, v) in [("mean", &s.mean), ("lo", &s.lo), ("hi", &s.hi)] {
                if v.len() != n {
                    return Err(bad(format!(
                        "steps has {n} values but {name} has {}",
                        v.len()
                    )));
                }
                if let Some(i) = v.iter().position(|x| x.is_infinite()) {
                    return Err(bad(format!(
                        "{name}[{i}] is {} (use NaN for no data)",
                        v[i]
                    )));
                }
            }
            if let Some(i) = s.steps.windows(2).position(|w| w[1] < w[0]) {
                return Err(bad(format!(
                    "steps go back from {} to {} at index {}",
                    s.steps[i],
                    s.steps[i + 1],
                    i + 1
                )));
            }
            if let Some(i) = (0..n).find(|&i| s.lo[i] > s.hi[i]) {
                return Err(bad(format!(
                    "lo[{i}] = {} is above hi[{i}] = {}",
                    s.lo[i], s.hi[i]
                )));
            }
        }
        Ok(())
    }

    /// The plot as an SVG document of `size` pixels.
    pub fn render_svg(&self, size: (u32, u32)) -> Result<String, PlotError> {
        self.validate()?;
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
            self.draw(&root)?;
            root.present().map_err(|e| PlotError::Draw(e.to_string()))?;
        }
        Ok(svg)
    }

    /// The plot as an RGB image of `size` pixels.
    pub fn render_png(&self, size: (u32, u32)) -> Result<RgbImage, PlotError> {
        self.validate()?;
        let mut buf = vec![0u8; size.0 as usize * size.1 as usize * 3];
        {
            let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
            self.draw(&root)?;
            root.present().map_err(|e| PlotError::Draw(e.to_string()))?;
        }
        Ok(RgbImage::from_raw(size.0, size.1, buf).expect("buffer has width * height * 3 bytes"))
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        register_plot_fonts();
        let err = |e: DrawingAreaErrorKind<DB::ErrorType>| PlotError::Draw(e.to_string());
        root.fill(&WHITE).map_err(err)?;
        let (w, _) = root.dim_in_pixel();
        let header_h = if self.subtitle.is_empty() { 44 } else { 68 };
        let (header, body) = root.split_vertically(header_h);
        let centred = |size: u32| {
            TextStyle::from(("sans-serif", size).into_font()).pos(Pos::new(HPos::Center, VPos::Top))
        };
        header
            .draw_text(&self.title, &centred(24), (w as i32 / 2, 12))
            .map_err(err)?;
        if !self.subtitle.is_empty() {
            header
                .draw_text(
                    &self.subtitle,
                    &centred(15).color(&RGBColor(90, 90, 90)),
                    (w as i32 / 2, 44),
                )
                .map_err(err)?;
        }

        let (x_range, y_range, empty) = self.ranges();
        let mut chart = ChartBuilder::on(&body)
            .margin_left(16)
            .margin_right(28)
            .margin_bottom(12)
            .x_label_area_size(52)
            .y_label_area_size(72)
            .build_cartesian_2d(x_range, y_range)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(self.x_label.as_str())
            .y_desc(self.y_label.as_str())
            .x_label_formatter(&|v| format_steps(*v))
            .y_label_formatter(&|v| format_value(*v))
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 17))
            .bold_line_style(BLACK.mix(0.12))
            .light_line_style(BLACK.mix(0.04))
            .draw()
            .map_err(err)?;
        if empty {
            // The ranges are 0..1 when there is no data.
            chart
                .draw_series(std::iter::once(Text::new(
                    "no data yet",
                    (0.5, 0.5),
                    centred(20).color(&RGBColor(150, 150, 150)),
                )))
                .map_err(err)?;
        }

        // Bands under every line, so no band hides another series' line.
        for (i, s) in self.series.iter().enumerate() {
            let c = PALETTE[i % PALETTE.len()];
            for run in runs(s, |k| !s.lo[k].is_nan() && !s.hi[k].is_nan()) {
                if run.len() < 2 {
                    continue;
                }
                let mut pts: Vec<(f64, f64)> =
                    run.iter().map(|&k| (s.steps[k] as f64, s.hi[k])).collect();
                pts.extend(run.iter().rev().map(|&k| (s.steps[k] as f64, s.lo[k])));
                chart
                    .draw_series(std::iter::once(Polygon::new(pts, c.mix(0.18).filled())))
                    .map_err(err)?;
            }
        }
        for (i, s) in self.series.iter().enumerate() {
            let c = PALETTE[i % PALETTE.len()];
            let line = c.stroke_width(2);
            for run in runs(s, |k| !s.mean[k].is_nan()) {
                let pts = run.iter().map(|&k| (s.steps[k] as f64, s.mean[k]));
                if run.len() == 1 {
                    chart
                        .draw_series(pts.map(|p| Circle::new(p, 3, c.filled())))
                        .map_err(err)?;
                } else {
                    chart.draw_series(LineSeries::new(pts, line)).map_err(err)?;
                }
            }
            // The legend entry, drawn even for a series with no data yet.
            chart
                .draw_series(LineSeries::new(std::iter::empty::<(f64, f64)>(), line))
                .map_err(err)?
                .label(s.label.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(3))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .label_font(("sans-serif", 15))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.3))
            .draw()
            .map_err(err)?;
        Ok(())
    }

    /// Axis ranges covering every known value (with a margin), and whether
    /// there is no known value at all.
    fn ranges(&self) -> (std::ops::Range<f64>, std::ops::Range<f64>, bool) {
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for s in &self.series {
            for k in 0..s.steps.len() {
                let ys = [s.mean[k], s.lo[k], s.hi[k]];
                if ys.iter().all(|y| y.is_nan()) {
                    continue;
                }
                x0 = x0.min(s.steps[k] as f64);
                x1 = x1.max(s.steps[k] as f64);
                for y in ys.into_iter().filter(|y| !y.is_nan()) {
                    y0 = y0.min(y);
                    y1 = y1.max(y);
                }
            }
        }
        if x0 > x1 {
            return (0.0..1.0, 0.0..1.0, true);
        }
        if x1 - x0 < 1.0 {
            x1 = x0 + 1.0;
        }
        let pad = if y1 - y0 > 0.0 { 0.05 * (y1 - y0) } else { 1.0 };
        (x0..x1, (y0 - pad)..(y1 + pad), false)
    }
}

/// Indices of `s` where `known` holds, split into maximal contiguous runs.
fn runs(s: &Series, known: impl Fn(usize) -> bool) -> Vec<Vec<usize>> {
    let mut out: Vec<Vec<usize>> = Vec::new();
    let mut cur = Vec::new();
    for k in 0..s.steps.len() {
        if known(k) {
            cur.push(k);
        } else if !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// Step counts as a person reads them: 950, 12k, 1.5M.
fn format_steps(v: f64) -> String {
    let a = v.abs();
    if a >= 1e6 {
        trim(format!("{:.2}", v / 1e6)) + "M"
    } else if a >= 1e3 {
        trim(format!("{:.1}", v / 1e3)) + "k"
    } else {
        format!("{v:.0}")
    }
}

fn format_value(v: f64) -> String {
    trim(format!("{v:.2}"))
}

fn trim(s: String) -> String {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// Writes `STEM.png` and `STEM.svg` ([`CURVE_SIZE`]) into `dir`, creating
/// it if needed.
pub fn write_curves(plot: &CurvePlot, dir: &Path, stem: &str) -> Result<CurveFiles, PlotError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| PlotError::Io { path, source }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let files = CurveFiles {
        png: dir.join(format!("{stem}.png")),
        svg: dir.join(format!("{stem}.svg")),
    };
    let svg = plot.render_svg(CURVE_SIZE)?;
    std::fs::write(&files.svg, svg).map_err(io(&files.svg))?;
    plot.render_png(CURVE_SIZE)?
        .save_with_format(&files.png, image::ImageFormat::Png)
        .map_err(|source| PlotError::Encode {
            path: files.png.clone(),
            source,
        })?;
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two strategies, a rising and a flatter curve, with a NaN gap.
    fn example() -> CurvePlot {
        let steps: Vec<u64> = (0..60).map(|i| i * 2_500).collect();
        let curve = |rate: f64, gap: bool| {
            let mean: Vec<f64> = steps
                .iter()
                .enumerate()
                .map(|(i, &s)| {
                    if gap && (20..24).contains(&i) {
                        f64::NAN
                    } else {
                        -8.0 + 40.0 * (1.0 - (-(s as f64) * rate).exp()) + (i as f64 * 0.7).sin()
                    }
                })
                .collect();
            let lo = mean.iter().map(|m| m - 4.0).collect();
            let hi = mean.iter().map(|m| m + 4.0).collect();
            (mean, lo, hi)
        };
        let series = [("epsilon", 1.5e-5, false), ("convergence", 4e-5, true)]
            .into_iter()
            .map(|(label, rate, gap)| {
                let (mean, lo, hi) = curve(rate, gap);
                Series {
                    label: label.into(),
                    steps: steps.clone(),
                    mean,
                    lo,
                    hi,
                }
            })
            .collect();
        CurvePlot {
            title: "Cumulative reward per episode — hallway".into(),
            subtitle:
                "2 seeds per strategy, mean and 95% bootstrap band, moving average over 20 episodes"
                    .into(),
            x_label: "environment steps".into(),
            y_label: "cumulative reward per episode".into(),
            series,
        }
    }

    #[test]
    fn curves_write_a_png_of_the_right_size_and_an_svg_with_every_label() {
        let dir = std::env::temp_dir().join(format!("skyfollow-viz-curves-{}", std::process::id()));
        let plot = example();
        let files = write_curves(&plot, &dir, "curves").unwrap();
        let png = image::open(&files.png).unwrap();
        assert_eq!((png.width(), png.height()), CURVE_SIZE);
        let rgb = png.to_rgb8();
        // The first series' colour is on the picture (its line).
        let c = PALETTE[0];
        assert!(
            rgb.pixels().any(|p| p.0 == [c.0, c.1, c.2]),
            "no line pixels in the PNG"
        );
        let svg = std::fs::read_to_string(&files.svg).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        for label in [
            "epsilon",
            "convergence",
            "environment steps",
            "cumulative reward per episode",
        ] {
            assert!(svg.contains(label), "the SVG lacks {label:?}");
        }
        assert!(svg.contains("bootstrap band"), "the SVG lacks the subtitle");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn plots_with_no_data_yet_still_draw() {
        let mut plot = example();
        for s in &mut plot.series {
            s.mean.iter_mut().for_each(|v| *v = f64::NAN);
        }
        plot.series[1].steps.clear();
        plot.series[1].mean.clear();
        plot.series[1].lo.clear();
        plot.series[1].hi.clear();
        let svg = plot.render_svg((400, 300)).unwrap();
        assert!(svg.contains("convergence"));
        plot.series.iter_mut().for_each(|s| {
            s.lo.iter_mut().for_each(|v| *v = f64::NAN);
            s.hi.iter_mut().for_each(|v| *v = f64::NAN);
        });
        assert!(plot.render_svg((400, 300)).unwrap().contains("no data yet"));
    }

    #[test]
    fn bad_series_are_named_in_the_error() {
        let mut plot = example();
        plot.series[1].lo.pop();
        let e = plot.render_png((300, 200)).unwrap_err().to_string();
        assert!(e.contains("convergence") && e.contains("lo has 59"), "{e}");
        let mut plot = example();
        plot.series[0].steps.swap(3, 4);
        let e = plot.validate().unwrap_err().to_string();
        assert!(e.contains("epsilon") && e.contains("go back"), "{e}");
        let mut plot = example();
        plot.series[0].hi[7] = f64::INFINITY;
        assert!(plot
            .validate()
            .unwrap_err()
            .to_string()
            .contains("hi[7] is inf"));
        assert!(matches!(
            CurvePlot::default().validate(),
            Err(PlotError::NoSeries)
        ));
    }

    #[test]
    fn step_labels_read_as_people_write_them() {
        assert_eq!(format_steps(950.0), "950");
        assert_eq!(format_steps(12_000.0), "12k");
        assert_eq!(format_steps(12_500.0), "12.5k");
        assert_eq!(format_steps(1_500_000.0), "1.5M");
        assert_eq!(format_value(-2.50), "-2.5");
    }
}
