//! The drone's flight model: a velocity-controlled multirotor. Commanded
//! body-frame forward/vertical speed and yaw rate are tracked through a
//! first-order lag whose acceleration is clipped, integrated at a fixed step.

use crate::api::{Pose, VehicleState, VelocityCommand};
use crate::config::SimConfig;
use glam::{Vec2, Vec3};

/// Lag and limits of the flight model, taken from [`SimConfig`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlightModel {
    pub velocity_lag: f32,
    pub yaw_rate_lag: f32,
    pub max_horizontal_accel: f32,
    pub max_vertical_accel: f32,
    /// rad/s^2
    pub max_yaw_accel: f32,
}

impl FlightModel {
    pub fn from_config(c: &SimConfig) -> Self {
        Self {
            velocity_lag: c.velocity_lag,
            yaw_rate_lag: c.yaw_rate_lag,
            max_horizontal_accel: c.max_horizontal_accel,
            max_vertical_accel: c.max_vertical_accel,
            max_yaw_accel: c.max_yaw_accel_deg.to_radians(),
        }
    }
}

/// Position, velocity, heading and yaw rate of the drone.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Drone {
    pub position: Vec3,
    /// World NED, m/s.
    pub velocity: Vec3,
    pub yaw: f32,
    pub yaw_rate: f32,
}

impl Drone {
    /// Advances by `dt` seconds towards `cmd`.
    pub fn step(&mut self, cmd: &VelocityCommand, model: &FlightModel, dt: f32) {
        let (s, c) = self.yaw.sin_cos();
        let want = Vec3::new(c * cmd.forward, s * cmd.forward, cmd.vertical);
        let mut accel = (want - self.velocity) / model.velocity_lag;
        let h = Vec2::new(accel.x, accel.y).clamp_length_max(model.max_horizontal_accel);
        accel = h.extend(
            accel
                .z
                .clamp(-model.max_vertical_accel, model.max_vertical_accel),
        );
        // Never overshoot the target within one step.
        let dv = (accel * dt).clamp_length_max((want - self.velocity).length());
        self.velocity += dv;
        self.position += self.velocity * dt;

        let yaw_acc = ((cmd.yaw_rate - self.yaw_rate) / model.yaw_rate_lag)
            .clamp(-model.max_yaw_accel, model.max_yaw_accel);
        let dr = yaw_acc * dt;
        let gap = cmd.yaw_rate - self.yaw_rate;
        self.yaw_rate += if dr.abs() > gap.abs() { gap } else { dr };
        self.yaw = wrap_angle(self.yaw + self.yaw_rate * dt);
    }

    /// Stops dead (after a collision).
    pub fn stop(&mut self) {
        self.velocity = Vec3::ZERO;
        self.yaw_rate = 0.0;
    }

    pub fn pose(&self) -> Pose {
        Pose {
            position: self.position,
            yaw: self.yaw,
            pitch: 0.0,
            roll: 0.0,
        }
    }

    pub fn state(&self) -> VehicleState {
        VehicleState {
            pose: self.pose(),
            velocity: self.velocity,
            yaw_rate: self.yaw_rate,
        }
    }
}

/// `a` wrapped into `(-pi, pi]`.
pub fn wrap_angle(a: f32) -> f32 {
    use std::f32::consts::{PI, TAU};
    let r = (a + PI).rem_euclid(TAU) - PI;
    if r <= -PI {
        r + TAU
    } else {
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> FlightModel {
        FlightModel::from_config(&SimConfig::default())
    }

    #[test]
    fn tracks_forward_command_with_lag_and_accel_limit() {
        let m = model();
        let mut d = Drone {
            yaw: std::f32::consts::FRAC_PI_2,
            ..Default::default()
        };
        let cmd = VelocityCommand {
            forward: 2.0,
            vertical: 0.0,
            yaw_rate: 0.0,
        };
        d.step(&cmd, &m, 0.01);
        // First step: the accel limit (4 m/s^2) binds, not the lag (10 m/s^2).
        assert!(
            (d.velocity.length() - 0.04).abs() < 1e-5,
            "{:?}",
            d.velocity
        );
        for _ in 0..300 {
            d.step(&cmd, &m, 0.01);
        }
        // Facing east (yaw 90 degrees): forward is +y.
        assert!(
            (d.velocity.y - 2.0).abs() < 1e-3 && d.velocity.x.abs() < 1e-3,
            "{:?}",
            d.velocity
        );
        assert!(d.position.y > 4.0);
    }

    #[test]
    fn yaw_rate_follows_and_turns_right() {
        let m = model();
        let mut d = Drone::default();
        let cmd = VelocityCommand {
            forward: 0.0,
            vertical: 0.0,
            yaw_rate: 0.5,
        };
        for _ in 0..200 {
            d.step(&cmd, &m, 0.01);
        }
        assert!((d.yaw_rate - 0.5).abs() < 1e-4);
        assert!(d.yaw > 0.8 && d.yaw < 1.0, "{}", d.yaw);
    }

    #[test]
    fn wraps_angles() {
        assert!((wrap_angle(3.0 * std::f32::consts::PI) - std::f32::consts::PI).abs() < 1e-5);
        assert!((wrap_angle(-0.5) + 0.5).abs() < 1e-6);
    }
}
