//! Visualisation: previews, maps, recordings, plots.
//!
//! [`map`] draws the top-down map of a world (reused per frame by
//! recordings, with trails); [`images`] turns camera images into RGB;
//! [`preview`] puts them side by side.
//!
//! [`curves`] plots learning curves (the article's Figure 9) to PNG and SVG;
//! [`record`] renders episode frames and writes them as a GIF (Figures
//! 10-11), [`episode`] collects them from a live `FollowEnv`.
//!
//! Everything but [`curves`] (plotters) is drawn with one raster stack on
//! `image::RgbImage`:
//! [`draw`]'s clipped lines, discs and rectangles, and [`text`]'s embedded
//! font (so no system fonts are needed).
//!
//! - [`image_io`]: PNG/JPEG files to and from the simulator's [`skyfollow_sim::Image`].
//! - [`annotate`]: detection boxes and labels drawn into an image.

pub mod draw;
pub mod images;
pub mod map;
pub mod preview;

pub use map::{draw_map, MapView};
pub use preview::preview;

pub mod curves;
pub mod text;

pub use curves::{write_curves, CurveFiles, CurvePlot, PlotError, Series};
pub mod record;

pub use record::{
    action_label, render_frame, world_map, write_gif, GifStats, GifWriter, RecordError,
    RecordStyle, StepRecord,
};
pub mod episode;

pub use episode::record_episode;

pub mod annotate;
pub mod image_io;
pub mod sheet;

pub use sheet::contact_sheet;
