//! [`AirSimConfig`]: the `[airsim]` section of a config file, one struct for
//! both readers of it: the [`AirSimClient`](crate::AirSimClient) takes how
//! to reach the server (`addr`, `vehicle_name`, timeouts, retries), the
//! [`AirSimSim`](crate::AirSimSim) backend and the
//! [`AirSimDetector`](crate::AirSimDetector) the rest (camera, person,
//! lock-step, detection radius).

use serde::{Deserialize, Serialize};

/// The `[airsim]` section of a config file. Defaults match AirSim's.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AirSimConfig {
    /// Server `HOST:PORT`. Default `127.0.0.1:41451`, AirSim's port.
    pub addr: String,
    /// Vehicle name sent with vehicle calls. Default `""`: the server's
    /// default vehicle, as in the Python client.
    pub vehicle_name: String,
    /// Camera to render through. Default `"0"` (AirSim's front camera).
    pub camera_name: String,
    /// Wildcard (`*`, `?`) naming the person among the scene objects; the
    /// first match in name order is followed. Default `Person*`.
    pub person_pattern: String,
    /// Scene object whose world pose is the vehicle's (AirSim reports vehicle
    /// poses relative to the start point, objects in world coordinates).
    /// Default `SimpleFlight`, as `skyfollow serve` names it; if no such
    /// object exists the start point is taken as the world origin.
    pub vehicle_object: String,
    /// Pause the world and step it with `simContinueForTime` (default true).
    /// With false, moves run in real time and `apply` waits for each.
    pub lock_step: bool,
    /// Radius of AirSim's detection filter for `airsim-detections`, metres
    /// (default 200).
    pub detection_radius_m: f64,
    /// Seconds to wait for a TCP connection. Default 5.
    pub connect_timeout_s: f64,
    /// Seconds to wait for any one answer. Default 60 (a `takeoff` in a real
    /// AirSim takes several seconds; images of big cameras take a while).
    pub call_timeout_s: f64,
    /// Connection attempts before giving up, the first included. Default 5.
    pub connect_attempts: u32,
    /// Wait before the second attempt, seconds; doubles each time. Default 0.2.
    pub backoff_s: f64,
}

impl Default for AirSimConfig {
    fn default() -> Self {
        Self {
            addr: "127.0.0.1:41451".into(),
            vehicle_name: String::new(),
            camera_name: "0".into(),
            person_pattern: "Person*".into(),
            vehicle_object: crate::server::VEHICLE_NAME.into(),
            lock_step: true,
            detection_radius_m: 200.0,
            connect_timeout_s: 5.0,
            call_timeout_s: 60.0,
            connect_attempts: 5,
            backoff_s: 0.2,
        }
    }
}

impl AirSimConfig {
    /// The default config for the server at `addr` (`--airsim-addr`).
    pub fn at(addr: &str) -> Self {
        Self {
            addr: addr.to_string(),
            ..Self::default()
        }
    }

    /// Checks every value; the error names the key and what was expected.
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [
            ("connect_timeout_s", self.connect_timeout_s),
            ("call_timeout_s", self.call_timeout_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!(
                    "bad value for `airsim.{name}`: {v}: expected a positive number of seconds"
                ));
            }
        }
        if !(self.backoff_s.is_finite() && self.backoff_s >= 0.0) {
            return Err(format!(
                "bad value for `airsim.backoff_s`: {}: expected seconds >= 0",
                self.backoff_s
            ));
        }
        if self.connect_attempts == 0 {
            return Err("bad value for `airsim.connect_attempts`: 0: expected at least 1".into());
        }
        if !(self.detection_radius_m.is_finite() && self.detection_radius_m > 0.0) {
            return Err(format!(
                "bad value for `airsim.detection_radius_m`: {}: expected a positive distance in metres",
                self.detection_radius_m
            ));
        }
        if self.person_pattern.is_empty() {
            return Err(
                "bad value for `airsim.person_pattern`: \"\": expected a wildcard such as \"Person*\"".into(),
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_section_reads_its_keys_and_refuses_typos_and_bad_values() {
        #[derive(Deserialize)]
        struct File {
            airsim: AirSimConfig,
        }
        let read = |t: &str| toml::from_str::<File>(t).map(|f| f.airsim);
        let a = read(
            "[airsim]\naddr = \"127.0.0.1:4000\"\nperson_pattern = \"Woman?\"\nconnect_timeout_s = 3\nconnect_attempts = 2\n",
        )
        .unwrap();
        assert_eq!(a.addr, "127.0.0.1:4000");
        assert_eq!(a.person_pattern, "Woman?");
        assert_eq!(a.connect_timeout_s, 3.0);
        assert_eq!(a.connect_attempts, 2);
        assert_eq!(a.call_timeout_s, 60.0);
        assert_eq!(a.camera_name, "0");
        assert!(a.lock_step);
        let def = AirSimConfig::default();
        assert_eq!(def.addr, "127.0.0.1:41451");
        assert_eq!(def.person_pattern, "Person*");
        for typo in ["adress = \"x\"", "conect_attempts = 1", "camera = \"1\""] {
            let key = typo.split(' ').next().unwrap();
            let e = read(&format!("[airsim]\n{typo}\n"))
                .err()
                .unwrap()
                .to_string();
            assert!(e.contains(&format!("unknown field `{key}`")), "{e}");
        }
        type Spoil = fn(&mut AirSimConfig);
        let bad: [(Spoil, &str); 4] = [
            (|c| c.call_timeout_s = 0.0, "call_timeout_s`: 0"),
            (|c| c.connect_attempts = 0, "connect_attempts`: 0"),
            (|c| c.detection_radius_m = -1.0, "detection_radius_m`: -1"),
            (|c| c.person_pattern.clear(), "person_pattern`: \"\""),
        ];
        for (spoil, want) in bad {
            let mut c = def.clone();
            spoil(&mut c);
            let e = c.validate().unwrap_err();
            assert!(
                e.contains(&format!("bad value for `airsim.{want}: expected")),
                "{e}"
            );
        }
    }
}
