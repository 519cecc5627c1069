//! CNN person detectors.
