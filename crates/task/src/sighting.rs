//! Where the person was last seen: placed in the world from their box and
//! the drone's odometry, and remembered once the boxes stop (the person
//! behind a partition, or out of view). The guard keeps clear of the
//! person it places; the state encoder's `target` paints where they were,
//! so that a follower knows which way to look for them again.

use crate::seen::{whole, FrameGeometry, PERSON_HEIGHT};
use glam::{Vec2, Vec3};

/// Shoulder width (m) for the distance of a box cut by the frame's top or
/// bottom, whose height says nothing.
pub(crate) const PERSON_WIDTH: f32 = 0.5;

/// Where the person stands (world xy), from `bbox` (normalised
/// `[x0, y0, x1, y1]`) in a frame of `geometry` seen from `eye` at heading
/// `yaw`: the box centre's bearing, and its height (or, cut by the frame's
/// top or bottom, its width) for the distance.
pub fn place(bbox: &[f32; 4], geometry: &FrameGeometry, eye: Vec3, yaw: f32) -> Vec2 {
    let (w, h) = (geometry.width as f32, geometry.height as f32);
    let focal = geometry.focal();
    let distance = if whole(bbox) {
        focal * PERSON_HEIGHT / ((bbox[3] - bbox[1]) * h).max(1.0)
    } else {
        focal * PERSON_WIDTH / ((bbox[2] - bbox[0]) * w).max(1.0)
    };
    let bearing = (((bbox[0] + bbox[2]) / 2.0 - 0.5) * w / focal).atan();
    let (s, c) = (yaw + bearing).sin_cos();
    eye.truncate() + Vec2::new(c, s) * distance
}

/// The person's last sighting, and their walk then.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sighting {
    /// Where they stood (world xy, m).
    pub at: Vec2,
    /// Their velocity (m/s), smoothed over the boxes that followed one
    /// another; zero after a single box.
    pub velocity: Vec2,
    /// Seconds since.
    pub age: f32,
}

/// Boxes further apart than this (s) do not give a velocity.
const VELOCITY_GAP: f32 = 0.6;
/// Each new box's share of the smoothed velocity.
const VELOCITY_GAIN: f32 = 0.3;
/// The fastest walk (m/s) a pair of boxes may give (their distances from
/// the box height are noisy).
const MAX_SPEED: f32 = 2.5;

/// The last sighting, updated every frame.
#[derive(Clone, Debug, Default)]
pub struct Tracker {
    last: Option<Sighting>,
}

impl Tracker {
    /// Forgets the person (a new episode).
    pub fn reset(&mut self) {
        self.last = None;
    }

    /// One frame, `dt` seconds after the last: the person placed from
    /// `bbox` if there is one, else the last sighting a frame older.
    pub fn update(
        &mut self,
        bbox: Option<&[f32; 4]>,
        geometry: &FrameGeometry,
        eye: Vec3,
        yaw: f32,
        dt: f32,
    ) {
        let Some(b) = bbox else {
            if let Some(s) = &mut self.last {
                s.age += dt;
            }
            return;
        };
        let at = place(b, geometry, eye, yaw);
        let velocity = match self.last {
            Some(s) if s.age + dt <= VELOCITY_GAP => {
                let v = ((at - s.at) / (s.age + dt)).clamp_length_max(MAX_SPEED);
                s.velocity + VELOCITY_GAIN * (v - s.velocity)
            }
            _ => Vec2::ZERO,
        };
        self.last = Some(Sighting {
            at,
            velocity,
            age: 0.0,
        });
    }

    /// The last sighting, if any.
    pub fn last(&self) -> Option<Sighting> {
        self.last
    }

    /// Where the person would be now had they walked on as they were seen
    /// walking for at most `horizon` seconds, and the sighting's age.
    pub fn predicted(&self, horizon: f32) -> Option<(Vec2, f32)> {
        self.last
            .map(|s| (s.at + s.velocity * s.age.min(horizon), s.age))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn geometry() -> FrameGeometry {
        FrameGeometry {
            width: 42,
            height: 42,
            fov_h: std::f32::consts::FRAC_PI_2,
            d_max: 20.0,
            rows: 0..42,
            range: 8.0,
            carve_stride: 1,
        }
    }

    /// A box of the whole figure, `rows` pixels tall, centred on column
    /// `x` of 42.
    fn bbox(x: f32, rows: f32) -> [f32; 4] {
        let (hw, hh) = (1.5 / 42.0, rows / 84.0);
        [x / 42.0 - hw, 0.5 - hh, x / 42.0 + hw, 0.5 + hh]
    }

    #[test]
    fn a_centred_box_is_placed_ahead_at_the_distance_its_height_gives() {
        let g = geometry();
        // focal 21 px: a 1.75 m figure 7.35 px tall stands 5 m away.
        let p = place(&bbox(21.0, 7.35), &g, Vec3::new(1.0, 2.0, -1.5), 0.0);
        assert!((p - Vec2::new(6.0, 2.0)).length() < 1e-3, "{p}");
        // Facing east (yaw +90 degrees, NED), ahead is +y.
        let p = place(
            &bbox(21.0, 7.35),
            &g,
            Vec3::ZERO,
            std::f32::consts::FRAC_PI_2,
        );
        assert!((p - Vec2::new(0.0, 5.0)).length() < 1e-3, "{p}");
    }

    #[test]
    fn the_sighting_ages_and_walks_on_when_the_boxes_stop() {
        let g = geometry();
        let mut t = Tracker::default();
        assert_eq!(t.predicted(1.0), None);
        // The same distance, the box drifting right: the person walks to
        // the drone's right.
        for k in 0..8 {
            let x = 21.0 + k as f32 * 0.5;
            t.update(Some(&bbox(x, 7.35)), &g, Vec3::ZERO, 0.0, 0.25);
        }
        let seen = t.last().unwrap();
        assert_eq!(seen.age, 0.0);
        assert!(seen.velocity.y > 0.1, "{seen:?}");
        for _ in 0..4 {
            t.update(None, &g, Vec3::ZERO, 0.0, 0.25);
        }
        let (p, age) = t.predicted(0.5).unwrap();
        assert_eq!(age, 1.0);
        assert!((p - (seen.at + seen.velocity * 0.5)).length() < 1e-5);
        t.reset();
        assert_eq!(t.last(), None);
    }
}
