//! [`FlyConfig`]: the `[fly]` section of a config file, every setting of
//! `skyfollow fly`: which autopilot, the setpoint stream, the arming
//! preconditions, the clamps, the fence and the failsafes. Each default is
//! written here and in `configs/defaults.toml` (a test keeps them equal).

use serde::{Deserialize, Serialize};

/// What a failsafe asks the autopilot for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FailsafeAction {
    /// PX4 Hold (AUTO.LOITER), ArduPilot LOITER: stop and hover in place.
    Hold,
    /// Land where it is.
    Land,
}

impl FailsafeAction {
    /// `hold` or `land`; the error names the key, the value and the choices.
    pub fn parse(key: &str, s: &str) -> Result<Self, String> {
        match s {
            "hold" => Ok(Self::Hold),
            "land" => Ok(Self::Land),
            other => Err(format!(
                "bad value for `fly.{key}`: {other:?}: expected \"hold\" or \"land\""
            )),
        }
    }
}

/// The `[fly]` section.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FlyConfig {
    /// `px4` (OFFBOARD) or `ardupilot` (GUIDED); `--autopilot` overrides.
    pub autopilot: String,
    /// skyfollow's MAVLink system id (1: the vehicle's own, as companion
    /// computers do) and component id (191, MAV_COMP_ID_ONBOARD_COMPUTER).
    pub system_id: u8,
    /// skyfollow's component id.
    pub component_id: u8,
    /// The autopilot's system and component ids (1 and 1 in SITL).
    pub target_system: u8,
    /// The autopilot's component id.
    pub target_component: u8,
    /// Rate of the velocity + yaw-rate setpoint stream, Hz (20).
    pub setpoint_hz: f64,
    /// Setpoints streamed before OFFBOARD is asked for, s (1.5: PX4 wants
    /// more than 1 s at more than 2 Hz).
    pub offboard_warmup_s: f64,
    /// Wait for each COMMAND_ACK, s, and how many times a command is sent.
    pub command_timeout_s: f64,
    /// Attempts per command (the first included).
    pub command_attempts: u32,
    /// Wait for the autopilot's first heartbeat and position estimate, s.
    pub connect_timeout_s: f64,
    /// The autopilot's heartbeat is lost after this silence: `fly` stops, s.
    pub heartbeat_timeout_s: f64,
    /// A position estimate older than this does not count for arming, s.
    pub position_timeout_s: f64,
    /// Without `--arm`, how long to wait for the pilot to arm, s.
    pub arm_wait_s: f64,
    /// Takeoff altitude above the arming point, m (ArduPilot's takeoff
    /// command; PX4 climbs to its `MIS_TAKEOFF_ALT`).
    pub takeoff_altitude_m: f32,
    /// Longest wait for the takeoff to finish, s.
    pub takeoff_timeout_s: f64,
    /// Largest horizontal speed sent, m/s.
    pub max_speed_m_s: f32,
    /// Largest vertical speed sent, m/s.
    pub max_vertical_m_s: f32,
    /// Largest yaw rate sent, deg/s.
    pub max_yaw_rate_deg_s: f32,
    /// Below this height above the arming point no descent is sent, m.
    pub min_altitude_m: f32,
    /// Above this height above the arming point no climb is sent, m.
    pub max_altitude_m: f32,
    /// Horizontal fence radius around the arming point, m: crossing it
    /// ends the flight with `fence_action`.
    pub fence_radius_m: f32,
    /// `hold` or `land` on a fence breach.
    pub fence_action: String,
    /// Person not detected this long: hold position (zero velocity), s.
    pub lost_hold_after_s: f64,
    /// Person not detected this long: `lost_action`, the flight ends, s.
    pub lost_timeout_s: f64,
    /// `hold` or `land` when the person stays lost.
    pub lost_action: String,
    /// An observation older than this (no fresh camera frame) stops the
    /// setpoint stream and commands Hold instead of sending zeros, s.
    pub stale_after_s: f64,
    /// `hold` or `land` at the end of a flight (the episode budget spent,
    /// or a collision).
    pub finish_action: String,
}

impl Default for FlyConfig {
    fn default() -> Self {
        Self {
            autopilot: "px4".into(),
            system_id: 1,
            component_id: 191,
            target_system: 1,
            target_component: 1,
            setpoint_hz: 20.0,
            offboard_warmup_s: 1.5,
            command_timeout_s: 1.0,
            command_attempts: 3,
            connect_timeout_s: 10.0,
            heartbeat_timeout_s: 3.0,
            position_timeout_s: 1.0,
            arm_wait_s: 30.0,
            takeoff_altitude_m: 1.5,
            takeoff_timeout_s: 30.0,
            max_speed_m_s: 3.0,
            max_vertical_m_s: 1.0,
            max_yaw_rate_deg_s: 90.0,
            min_altitude_m: 0.5,
            max_altitude_m: 10.0,
            fence_radius_m: 50.0,
            fence_action: "hold".into(),
            lost_hold_after_s: 1.0,
            lost_timeout_s: 10.0,
            lost_action: "hold".into(),
            stale_after_s: 1.0,
            finish_action: "land".into(),
        }
    }
}

impl FlyConfig {
    /// Checks every value; the error names the key and what was expected.
    pub fn validate(&self) -> Result<(), String> {
        crate::vehicle::Flavour::parse(&self.autopilot).map_err(|_| {
            format!(
                "bad value for `fly.autopilot`: {:?}: expected \"px4\" or \"ardupilot\"",
                self.autopilot
            )
        })?;
        for (key, v) in [
            ("setpoint_hz", self.setpoint_hz),
            ("command_timeout_s", self.command_timeout_s),
            ("connect_timeout_s", self.connect_timeout_s),
            ("heartbeat_timeout_s", self.heartbeat_timeout_s),
            ("position_timeout_s", self.position_timeout_s),
            ("takeoff_timeout_s", self.takeoff_timeout_s),
            ("lost_timeout_s", self.lost_timeout_s),
            ("stale_after_s", self.stale_after_s),
            ("max_speed_m_s", self.max_speed_m_s as f64),
            ("max_vertical_m_s", self.max_vertical_m_s as f64),
            ("max_yaw_rate_deg_s", self.max_yaw_rate_deg_s as f64),
            ("max_altitude_m", self.max_altitude_m as f64),
            ("fence_radius_m", self.fence_radius_m as f64),
            ("takeoff_altitude_m", self.takeoff_altitude_m as f64),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!(
                    "bad value for `fly.{key}`: {v}: expected a positive number"
                ));
            }
        }
        for (key, v) in [
            ("offboard_warmup_s", self.offboard_warmup_s),
            ("arm_wait_s", self.arm_wait_s),
            ("lost_hold_after_s", self.lost_hold_after_s),
            ("min_altitude_m", self.min_altitude_m as f64),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!(
                    "bad value for `fly.{key}`: {v}: expected a number >= 0"
                ));
            }
        }
        if self.setpoint_hz <= 2.0 {
            return Err(format!(
                "bad value for `fly.setpoint_hz`: {}: expected more than 2 Hz (PX4 leaves offboard below it)",
                self.setpoint_hz
            ));
        }
        if self.command_attempts == 0 {
            return Err("bad value for `fly.command_attempts`: 0: expected at least 1".into());
        }
        if self.min_altitude_m >= self.max_altitude_m {
            return Err(format!(
                "bad value for `fly.min_altitude_m`: {}: expected less than `fly.max_altitude_m` ({})",
                self.min_altitude_m, self.max_altitude_m
            ));
        }
        if self.lost_hold_after_s > self.lost_timeout_s {
            return Err(format!(
                "bad value for `fly.lost_hold_after_s`: {}: expected at most `fly.lost_timeout_s` ({})",
                self.lost_hold_after_s, self.lost_timeout_s
            ));
        }
        FailsafeAction::parse("fence_action", &self.fence_action)?;
        FailsafeAction::parse("lost_action", &self.lost_action)?;
        FailsafeAction::parse("finish_action", &self.finish_action)?;
        Ok(())
    }

    /// The failsafe action of `key` (validated).
    pub fn action(&self, key: &str) -> FailsafeAction {
        let v = match key {
            "fence_action" => &self.fence_action,
            "lost_action" => &self.lost_action,
            _ => &self.finish_action,
        };
        FailsafeAction::parse(key, v).unwrap_or(FailsafeAction::Hold)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_section_reads_its_keys_and_refuses_typos_and_bad_values() {
        #[derive(Deserialize)]
        struct File {
            fly: FlyConfig,
        }
        let read = |t: &str| toml::from_str::<File>(t).map(|f| f.fly);
        let f = read("[fly]\nautopilot = \"ardupilot\"\nfence_radius_m = 12\n").unwrap();
        assert_eq!(f.autopilot, "ardupilot");
        assert_eq!(f.fence_radius_m, 12.0);
        assert_eq!(f.setpoint_hz, 20.0);
        f.validate().unwrap();
        let e = read("[fly]\nfence_radius = 3\n").err().unwrap().to_string();
        assert!(e.contains("unknown field `fence_radius`"), "{e}");
        type Spoil = fn(&mut FlyConfig);
        let bad: [(Spoil, &str); 7] = [
            (|c| c.autopilot = "inav".into(), "autopilot`: \"inav\""),
            (|c| c.setpoint_hz = 2.0, "setpoint_hz`: 2"),
            (|c| c.fence_radius_m = 0.0, "fence_radius_m`: 0"),
            (|c| c.lost_action = "rtl".into(), "lost_action`: \"rtl\""),
            (|c| c.min_altitude_m = 20.0, "min_altitude_m`: 20"),
            (|c| c.lost_hold_after_s = 11.0, "lost_hold_after_s`: 11"),
            (|c| c.command_attempts = 0, "command_attempts`: 0"),
        ];
        for (spoil, want) in bad {
            let mut c = FlyConfig::default();
            spoil(&mut c);
            let e = c.validate().unwrap_err();
            assert!(
                e.contains(&format!("bad value for `fly.{want}")) && e.contains("expected"),
                "{e}"
            );
        }
    }
}
