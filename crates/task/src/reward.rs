//! The reward of docs/design.md ("The task"), one pure function so tests
//! can pin it down.

use crate::config::RewardConfig;
use crate::detector::Detection;
use skyfollow_sim::VelocityCommand;

/// `sqrt(2)/2`: the largest centring error `l` (box centre in a corner), so a
/// centred person earns this much and a cornered one nothing.
pub const MAX_CENTRING_ERROR: f32 = std::f32::consts::FRAC_1_SQRT_2;

/// Distance of the box centre from the image centre, normalised coordinates.
pub fn centring_error(detection: &Detection) -> f32 {
    error_from(detection, 0.5)
}

/// Distance of the box centre from `(0.5, centre_y)`, normalised coordinates.
fn error_from(detection: &Detection, centre_y: f32) -> f32 {
    let (cx, cy) = detection.centre();
    ((cx - 0.5).powi(2) + (cy - centre_y).powi(2)).sqrt()
}

/// What happened on one step, as the reward sees it.
pub struct StepOutcome<'a> {
    pub collided: bool,
    /// The person, if detected after the step.
    pub detection: Option<&'a Detection>,
    /// Whether the person was detected before the step (for `lost_penalty`).
    pub was_detected: bool,
    /// The command that was held.
    pub command: VelocityCommand,
    /// How long it was held, seconds.
    pub dt: f32,
}

/// The reward for one step.
///
/// - collision: `collision` (-10);
/// - detected: `tracking_weight * (sqrt(2)/2 - l)`, `l` measured from
///   `(0.5, centre_y)` (the image centre by default), plus the optional
///   distance term;
/// - not detected: `search_weight * v * cos(omega) * dt`, minus the optional
///   `lost_penalty` when the person was seen on the step before.
pub fn reward(cfg: &RewardConfig, o: &StepOutcome) -> f32 {
    if o.collided {
        return cfg.collision;
    }
    match o.detection {
        Some(d) => {
            let mut r = cfg.tracking_weight * (MAX_CENTRING_ERROR - error_from(d, cfg.centre_y));
            if cfg.distance_weight != 0.0 {
                let h = d.bbox[3] - d.bbox[1];
                r -= cfg.distance_weight * (h - cfg.target_box_height).abs();
            }
            r
        }
        None => {
            let v = o.command.forward;
            let omega = o.command.yaw_rate;
            let mut r = cfg.search_weight * v * omega.cos() * o.dt;
            if o.was_detected {
                r -= cfg.lost_penalty;
            }
            r
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn det(bbox: [f32; 4]) -> Detection {
        Detection {
            class: "person".into(),
            score: 1.0,
            bbox,
        }
    }
    fn outcome(detection: Option<&Detection>) -> StepOutcome<'_> {
        StepOutcome {
            collided: false,
            detection,
            was_detected: false,
            command: VelocityCommand {
                forward: 2.0,
                vertical: 0.0,
                yaw_rate: 0.5,
            },
            dt: 0.25,
        }
    }

    #[test]
    fn centred_box_earns_half_sqrt_two() {
        let d = det([0.4, 0.3, 0.6, 0.7]);
        let r = reward(&RewardConfig::default(), &outcome(Some(&d)));
        assert!((r - 2f32.sqrt() / 2.0).abs() < 1e-6, "{r}");
    }

    #[test]
    fn box_in_a_corner_earns_nothing() {
        let d = det([0.0, 0.0, 0.0, 0.0]);
        let r = reward(&RewardConfig::default(), &outcome(Some(&d)));
        assert!(r.abs() < 1e-6, "{r}");
        let d = det([1.0, 1.0, 1.0, 1.0]);
        assert!(reward(&RewardConfig::default(), &outcome(Some(&d))).abs() < 1e-6);
    }

    #[test]
    fn centre_y_moves_where_the_box_earns_most() {
        let cfg = RewardConfig {
            centre_y: 0.75,
            ..RewardConfig::default()
        };
        let low = det([0.4, 0.6, 0.6, 0.9]);
        let mid = det([0.4, 0.3, 0.6, 0.7]);
        let (r_low, r_mid) = (
            reward(&cfg, &outcome(Some(&low))),
            reward(&cfg, &outcome(Some(&mid))),
        );
        assert!((r_low - 2f32.sqrt() / 2.0).abs() < 1e-6, "{r_low}");
        assert!((r_mid - (2f32.sqrt() / 2.0 - 0.25)).abs() < 1e-6, "{r_mid}");
        // The measure stays the article's: distance from the image centre.
        assert!((centring_error(&low) - 0.25).abs() < 1e-6);
    }

    #[test]
    fn collision_gives_minus_ten_even_when_detected() {
        let d = det([0.4, 0.4, 0.6, 0.6]);
        let mut o = outcome(Some(&d));
        o.collided = true;
        assert_eq!(reward(&RewardConfig::default(), &o), -10.0);
    }

    #[test]
    fn no_detection_rewards_fast_straight_flight() {
        let r = reward(&RewardConfig::default(), &outcome(None));
        assert!((r - 2.0 * 0.5f32.cos() * 0.25).abs() < 1e-6, "{r}");
    }

    #[test]
    fn optional_terms_are_off_by_default_and_work_when_on() {
        let mut cfg = RewardConfig::default();
        let d = det([0.45, 0.0, 0.55, 1.0]); // centred, full height
        let base = reward(&cfg, &outcome(Some(&d)));
        cfg.distance_weight = 1.0;
        cfg.target_box_height = 0.5;
        assert!((reward(&cfg, &outcome(Some(&d))) - (base - 0.5)).abs() < 1e-6);
        cfg.lost_penalty = 1.0;
        let mut o = outcome(None);
        let searching = reward(&RewardConfig::default(), &o);
        o.was_detected = true;
        assert!((reward(&cfg, &o) - (searching - 1.0)).abs() < 1e-6);
    }
}
