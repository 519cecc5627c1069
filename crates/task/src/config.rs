//! The follow task's configuration: the `[task]` section of a run config.
//!
//! Every default is declared here, next to the field it sets, and is what the
//! article used where the article says. `configs/defaults.toml` repeats them
//! with the same comments, and a test keeps the two equal.

use serde::{Deserialize, Serialize};

/// `[task]`: control, episode length, actions, reward, observation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TaskConfig {
    /// Seconds each action's velocity command is held (the article: 4 Hz).
    pub control_period: f32,
    /// Steps after which an episode is truncated (not terminated).
    pub max_steps: usize,
    /// The discrete action table. The default is the article's 8 actions,
    /// none of which moves backwards; `configs/actions-17.toml` adds the nine
    /// backward and hover actions the article proposes (see
    /// [`ActionSpec::backward_table`]).
    pub actions: Vec<ActionSpec>,
    pub reward: RewardConfig,
    pub observation: ObservationConfig,
}

impl Default for TaskConfig {
    fn default() -> Self {
        Self {
            control_period: 0.25,
            max_steps: 600,
            actions: ActionSpec::article_table(),
            reward: RewardConfig::default(),
            observation: ObservationConfig::default(),
        }
    }
}

/// One action: a body-frame velocity command.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActionSpec {
    /// Forward speed, m/s (negative flies backwards, 0 hovers).
    pub forward: f32,
    /// Vertical speed, m/s, NED: + is down.
    pub vertical: f32,
    /// Yaw rate, degrees/s, + turns right.
    pub yaw_rate_deg: f32,
}

impl ActionSpec {
    /// The article's 8 actions: forward at 1 or 2 m/s, turning at 30 deg/s,
    /// turning on the spot (0.25 m/s) at 60 deg/s, climbing or descending.
    pub fn article_table() -> Vec<ActionSpec> {
        vec![
            a(1.0, 0.0, 0.0),
            a(2.0, 0.0, 0.0),
            a(1.0, 0.0, -30.0),
            a(1.0, 0.0, 30.0),
            a(0.25, 0.0, -60.0),
            a(0.25, 0.0, 60.0),
            a(1.0, -0.5, 0.0),
            a(1.0, 0.5, 0.0),
        ]
    }

    /// The article's 8 actions plus the nine it proposes and did not try
    /// ("moving backwards in three dimensions would add nine additional
    /// actions"): backwards straight, turning left or right, climbing or
    /// descending, and fast; hovering in place, climbing or descending.
    /// With them the drone can give way to a person walking into it, or rise
    /// over them (the Hallway is 3 m high, the person 1.75 m).
    pub fn backward_table() -> Vec<ActionSpec> {
        let mut t = Self::article_table();
        t.extend([
            a(-1.0, 0.0, 0.0),
            a(-1.0, 0.0, -30.0),
            a(-1.0, 0.0, 30.0),
            a(-1.0, -0.5, 0.0),
            a(-1.0, 0.5, 0.0),
            a(-2.0, 0.0, 0.0),
            a(0.0, 0.0, 0.0),
            a(0.0, -0.5, 0.0),
            a(0.0, 0.5, 0.0),
        ]);
        t
    }

    /// Whether the action moves the drone backwards.
    pub fn is_backward(&self) -> bool {
        self.forward < 0.0
    }
}

fn a(forward: f32, vertical: f32, yaw_rate_deg: f32) -> ActionSpec {
    ActionSpec {
        forward,
        vertical,
        yaw_rate_deg,
    }
}

/// `[task.reward]`: the article's three terms and two optional extras.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardConfig {
    /// Reward on a collision (the episode then terminates).
    pub collision: f32,
    /// Weight of `sqrt(2)/2 - l` when the person is detected (`l`: distance
    /// of the box centre from the point `(0.5, centre_y)`, normalised
    /// coordinates).
    pub tracking_weight: f32,
    /// Height in the image (0 top, 1 bottom) where the tracking term wants
    /// the box centre. The article centres it (0.5), which holds the drone
    /// at the person's waist, in the way of a person who turns back; about
    /// 0.75 holds it above their head, so they can walk under it.
    pub centre_y: f32,
    /// Weight of `v * cos(omega) * dt` when the person is not detected
    /// (Xie et al.: fast, straight, collision-free search).
    pub search_weight: f32,
    /// Optional, off at 0: weight of `-|h - target_box_height|` when detected,
    /// `h` the box height as a fraction of the image (keep a distance).
    pub distance_weight: f32,
    /// Box height (fraction of the image) the distance term aims for.
    pub target_box_height: f32,
    /// Optional, off at 0: subtracted on the step the person is lost after
    /// being seen on the previous step.
    pub lost_penalty: f32,
}

impl Default for RewardConfig {
    fn default() -> Self {
        Self {
            collision: -10.0,
            tracking_weight: 1.0,
            centre_y: 0.5,
            search_weight: 1.0,
            distance_weight: 0.0,
            target_box_height: 0.5,
            lost_penalty: 0.0,
        }
    }
}

/// `[task.observation]`: the state the agent sees.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObservationConfig {
    /// Width of each frame fed to the agent, pixels.
    pub width: usize,
    /// Height of each frame, pixels.
    pub height: usize,
    /// Frames stacked into one observation (`k`).
    pub stack: usize,
    /// Depth (m) that maps to 1.0 (white); farther is clipped.
    pub d_max: f32,
    /// Paint the drone's own velocity, yaw rate and height into each
    /// frame's top two rows (`observation::PROPRIO_RANGES`).
    pub proprio: bool,
    /// Paint what the drone remembers round it into each frame's bottom
    /// two rows (`observation::SCAN_ROWS`): a [`crate::seen::SeenMap`]
    /// integrated from its own frames and odometry, read out as a ring of
    /// distances, so that a follower knows what is behind it.
    pub scan: bool,
    /// Paint where the person was last seen into the two rows under the
    /// top (under `proprio`'s, when it is on; `observation::TARGET_ROWS`):
    /// their bearing round the drone, how long ago and how far, from a
    /// [`crate::sighting::Tracker`] of the boxes and the odometry, so that
    /// a follower that lost the person knows which way they went.
    pub target: bool,
}

impl ObservationConfig {
    /// The painting switch `proprio`, `scan` or `target` by name (policy
    /// files record them under these names); `None` for another name.
    pub fn painted_mut(&mut self, name: &str) -> Option<&mut bool> {
        match name {
            "proprio" => Some(&mut self.proprio),
            "scan" => Some(&mut self.scan),
            "target" => Some(&mut self.target),
            _ => None,
        }
    }

    /// Whether the painting `name` ([`Self::painted_mut`]) is on.
    pub fn painted(&self, name: &str) -> Option<bool> {
        match name {
            "proprio" => Some(self.proprio),
            "scan" => Some(self.scan),
            "target" => Some(self.target),
            _ => None,
        }
    }

    /// The first row `target` paints (under `proprio`'s).
    pub fn target_row(&self) -> usize {
        if self.proprio {
            crate::observation::PROPRIO_ROWS
        } else {
            0
        }
    }

    /// The rows of a frame that hold depth (the others are painted by
    /// `proprio`, `target` and `scan`).
    pub fn depth_rows(&self) -> std::ops::Range<usize> {
        let top = self.target_row()
            + if self.target {
                crate::observation::TARGET_ROWS
            } else {
                0
            };
        let bottom = if self.scan {
            crate::observation::SCAN_ROWS
        } else {
            0
        };
        top.min(self.height)..self.height.saturating_sub(bottom).max(top.min(self.height))
    }
}

impl Default for ObservationConfig {
    fn default() -> Self {
        Self {
            width: 84,
            height: 84,
            stack: 4,
            d_max: 20.0,
            proprio: false,
            scan: false,
            target: false,
        }
    }
}

/// The most frames one observation stacks: 16 frames of 4096x4096 are
/// 256 MiB, held several times over (the env, the replay batch).
pub const MAX_STACK: usize = 16;

/// A configuration value that cannot work, named by its TOML key.
#[derive(Debug, thiserror::Error)]
#[error("bad value for `{key}`: {problem}")]
pub struct ConfigError {
    pub key: String,
    pub problem: String,
}

fn bad(key: &str, problem: impl Into<String>) -> ConfigError {
    ConfigError {
        key: key.to_string(),
        problem: problem.into(),
    }
}

/// The error for the first of `values` (keys under `table`) that fails
/// `ok`: "bad value for `table.key`: VALUE: expected EXPECTED".
pub(crate) fn check_all(
    table: &str,
    values: &[(&str, f32)],
    ok: impl Fn(f32) -> bool,
    expected: &str,
) -> Result<(), ConfigError> {
    match values.iter().find(|(_, v)| !ok(*v)) {
        Some((k, v)) => Err(bad(
            &format!("{table}.{k}"),
            format!("{v}: expected {expected}"),
        )),
        None => Ok(()),
    }
}

/// The error for the first of `values` that is not a finite number.
fn all_finite(table: &str, values: &[(&str, f32)]) -> Result<(), ConfigError> {
    check_all(table, values, f32::is_finite, "a finite number")
}

impl TaskConfig {
    /// Checks values serde cannot: ranges and the action table.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let finite_pos = |v: f32| v.is_finite() && v > 0.0;
        if !finite_pos(self.control_period) {
            return Err(bad(
                "task.control_period",
                format!(
                    "{}: expected a positive number of seconds",
                    self.control_period
                ),
            ));
        }
        if self.max_steps == 0 {
            return Err(bad("task.max_steps", "0: expected a positive step limit"));
        }
        if self.actions.is_empty() {
            return Err(bad("task.actions", "[]: expected at least one action"));
        }
        for (i, a) in self.actions.iter().enumerate() {
            all_finite(
                &format!("task.actions[{i}]"),
                &skyfollow_sim::keyed!(a: forward, vertical, yaw_rate_deg),
            )?;
        }
        let o = &self.observation;
        if o.width == 0 || o.height == 0 {
            return Err(bad(
                "task.observation.width/height",
                format!("{}x{}: expected positive sizes", o.width, o.height),
            ));
        }
        let most = skyfollow_sim::config::MAX_IMAGE_SIDE;
        for (key, v) in [
            ("task.observation.width", o.width),
            ("task.observation.height", o.height),
        ] {
            if v > most {
                return Err(bad(key, format!("{v}: expected at most {most} pixels")));
            }
        }
        if o.stack == 0 || o.stack > MAX_STACK {
            return Err(bad(
                "task.observation.stack",
                format!("{}: expected 1 to {MAX_STACK} frames", o.stack),
            ));
        }
        let painted = o.height - o.depth_rows().len();
        if painted > 0 && o.height < painted + 8 {
            return Err(bad(
                "task.observation.height",
                format!(
                    "{}: expected at least {} rows with proprio/target/scan painting {painted}",
                    o.height,
                    painted + 8
                ),
            ));
        }
        if !finite_pos(o.d_max) {
            return Err(bad(
                "task.observation.d_max",
                format!("{}: expected a positive depth in metres", o.d_max),
            ));
        }
        let r = &self.reward;
        all_finite(
            "task.reward",
            &skyfollow_sim::keyed!(r: collision, tracking_weight, search_weight, distance_weight,
                target_box_height, lost_penalty),
        )?;
        if !(0.0..=1.0).contains(&r.centre_y) {
            return Err(bad(
                "task.reward.centre_y",
                format!(
                    "{}: expected a height in the image from 0 (top) to 1 (bottom)",
                    r.centre_y
                ),
            ));
        }
        Ok(())
    }
}
