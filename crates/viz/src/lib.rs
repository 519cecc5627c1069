//! Visualisation: previews, maps, recordings, plots.
