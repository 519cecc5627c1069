//! `servo`: a hand-written visual-servo follower, the classical controller a
//! user would try first.
//!
//! It uses only what the agent sees: the detected box and the depth image
//! (the newest frame of the observation). It yaws toward the box centre,
//! climbs or descends toward it, slows down when the box is large or the
//! depth ahead is near, and when the person is lost it turns toward the side
//! where it last saw them. When the table has backward actions (the 17-action
//! table), it backs away from a person about to walk into it and holds
//! still near them, instead of turning away. With `pass_under` (and a table
//! that can climb in place) it flies above the person's head instead and
//! lets them walk beneath it. The wanted command is then snapped to the
//! nearest action of the table.

use super::Policy;
use crate::config::{check_all, ConfigError};
use crate::env::StepInfo;
use crate::observation::Observation;
use serde::{Deserialize, Serialize};
use skyfollow_sim::VelocityCommand;

/// Gains and thresholds of the servo follower (`[servo]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ServoConfig {
    /// Yaw rate (deg/s) per unit of horizontal box-centre offset.
    pub yaw_gain: f32,
    /// Vertical offset of the box centre (normalised) beyond which it climbs
    /// or descends.
    pub vertical_deadband: f32,
    /// Box height (fraction of the image) above which the person is about
    /// to walk into the drone: it turns away.
    pub too_close_box_height: f32,
    /// Box height above which it weaves at the slowest speed.
    pub near_box_height: f32,
    /// Box height below which it flies at full speed.
    pub far_box_height: f32,
    /// Depth (m) ahead under which it creeps and turns away.
    pub obstacle_distance: f32,
    /// Fly above the person's head and let them walk under the drone: hold
    /// the height `ceiling_depth` sets, hover when near them, turn
    /// round after they pass (see [`ServoPolicy`]). Needs a table that can
    /// climb in place (the 17-action table; without one it is the plain
    /// servo) and a ceiling in reach of the camera's top row.
    pub pass_under: bool,
    /// `pass_under`: the depth (m) the image's top row should read, which
    /// sets the height it holds under a ceiling. The top row looks about 45
    /// degrees up at the default 90-degree field of view and the depth is
    /// the range along the ray, about 1.4x the clearance: 0.85 holds the
    /// drone about 0.6 m under the ceiling, 2.5 m up in the 3 m Hallway, its
    /// bottom 0.5 m above a 1.75 m person's head.
    #[serde(alias = "ceiling_clearance")]
    pub ceiling_depth: f32,
    /// `pass_under`: the most the image's bottom row may read (m; the floor,
    /// about 45 degrees down, at about 1.4x the drone's height), so that
    /// under a high ceiling or none (Simple, tall generated rooms) it holds
    /// about `floor_depth / 1.4` m instead of climbing out of the person's
    /// view: 3.5 caps it near 2.5 m. 0: no cap (the Hallway recipe).
    pub floor_depth: f32,
    /// `pass_under`: box height above which the drone hovers and lets the
    /// person come (seen from above, the box is shorter than at their height).
    pub hover_box_height: f32,
    /// `pass_under`: box height below which it flies at 2 m/s, else 1 m/s.
    pub cruise_box_height: f32,
    /// `pass_under`: nearest depth (m) beside it, at the horizon, under which
    /// it turns away from the wall or protrusion on that side.
    pub side_clearance: f32,
    /// `pass_under`: horizontal box-centre offset beyond which it turns
    /// toward the person.
    pub yaw_deadband: f32,
    /// The retired `pass_over` (climb in place when the person is too
    /// close: follow rate 0.09 in the Hallway), read so that older run
    /// directories still load; `pass_over = true` is refused.
    #[doc(hidden)]
    #[serde(
        rename = "pass_over",
        skip_serializing,
        deserialize_with = "retired_pass_over"
    )]
    pub retired_pass_over: (),
}

fn retired_pass_over<'de, D: serde::Deserializer<'de>>(d: D) -> Result<(), D::Error> {
    if bool::deserialize(d)? {
        return Err(serde::de::Error::custom(
            "`servo.pass_over` was retired: use `servo.pass_under = true` (fly above the person's head)",
        ));
    }
    Ok(())
}

impl Default for ServoConfig {
    fn default() -> Self {
        Self {
            yaw_gain: 300.0,
            vertical_deadband: 0.12,
            too_close_box_height: 0.7,
            near_box_height: 0.45,
            far_box_height: 0.3,
            obstacle_distance: 1.5,
            pass_under: false,
            ceiling_depth: 0.85,
            floor_depth: 0.0,
            hover_box_height: 0.3,
            cruise_box_height: 0.2,
            side_clearance: 0.8,
            yaw_deadband: 0.06,
            retired_pass_over: (),
        }
    }
}

impl ServoConfig {
    /// Checks every gain and threshold, naming the key: the yaw gain
    /// finite, depths and deadbands finite and >= 0 (`floor_depth` 0 is
    /// off), box heights fractions of the image.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let gains = skyfollow_sim::keyed!(self: yaw_gain);
        check_all("servo", &gains, f32::is_finite, "a finite number")?;
        let at_least_0 = skyfollow_sim::keyed!(self: vertical_deadband, obstacle_distance,
            ceiling_depth, floor_depth, side_clearance, yaw_deadband);
        let ok = |v: f32| v.is_finite() && v >= 0.0;
        check_all("servo", &at_least_0, ok, "a finite number >= 0")?;
        let heights = skyfollow_sim::keyed!(self: too_close_box_height, near_box_height,
            far_box_height, hover_box_height, cruise_box_height);
        let fraction = |v: f32| (0.0..=1.0).contains(&v);
        check_all(
            "servo",
            &heights,
            fraction,
            "a box height from 0 to 1 (of the image)",
        )
    }
}

pub struct ServoPolicy {
    cfg: ServoConfig,
    commands: Vec<VelocityCommand>,
    d_max: f32,
    /// +1 if the person was last seen right of centre, -1 if left.
    last_side: f32,
    /// The table has an action with a negative forward speed.
    can_back: bool,
    /// The table has an action that climbs without moving forward.
    can_climb_in_place: bool,
    /// Scratch for a row's centre third (its median): grown on the first
    /// step, then reused, so acting does not allocate.
    row: Vec<u8>,
}

impl ServoPolicy {
    /// `commands`: the action table; `d_max`: the depth that maps to 1.0.
    pub fn new(cfg: ServoConfig, commands: Vec<VelocityCommand>, d_max: f32) -> Self {
        let can_back = commands.iter().any(|c| c.forward < 0.0);
        let can_climb_in_place = commands
            .iter()
            .any(|c| c.forward == 0.0 && c.vertical < 0.0);
        Self {
            cfg,
            commands,
            d_max,
            last_side: 1.0,
            can_back,
            can_climb_in_place,
            row: Vec::new(),
        }
    }

    /// Nearest depth (m) in the central third of the newest frame, outside
    /// the person's box (which is painted white and hides the depth).
    fn depth_ahead(&self, obs: &Observation, bbox: Option<[f32; 4]>) -> (f32, f32, f32) {
        let (w, h) = (obs.width, obs.height);
        let f = obs.latest();
        let inside = |x: usize, y: usize| {
            bbox.is_some_and(|b| {
                let (u, v) = ((x as f32 + 0.5) / w as f32, (y as f32 + 0.5) / h as f32);
                u >= b[0] && u <= b[2] && v >= b[1] && v <= b[3]
            })
        };
        let scan = |x0: usize, x1: usize| {
            let mut m = u8::MAX;
            for y in h / 4..(3 * h) / 4 {
                for x in x0..x1 {
                    if !inside(x, y) {
                        m = m.min(f[y * w + x]);
                    }
                }
            }
            m as f32 / 255.0 * self.d_max
        };
        (
            scan(0, w / 3),
            scan(w / 3, (2 * w) / 3),
            scan((2 * w) / 3, w),
        )
    }

    /// Depths (m) the pass-under follower reads from the newest frame: the
    /// top row's (median of its centre third; the ceiling, under one), the
    /// bottom row's (the same outside the person's box, which is painted
    /// white; `None` when the box covers it), and the nearest depth in the
    /// left and right quarters of the horizon band (rows 2/5 to 3/5, clear
    /// of floor and ceiling).
    fn clearances(
        &mut self,
        obs: &Observation,
        bbox: Option<[f32; 4]>,
    ) -> (f32, Option<f32>, f32, f32) {
        let (w, h) = (obs.width, obs.height);
        let f = obs.latest();
        let d_max = self.d_max;
        let to_m = |v: u8| v as f32 / 255.0 * d_max;
        let median = |row: &mut [u8]| {
            row.sort_unstable();
            row.get(row.len() / 2).map(|&v| to_m(v))
        };
        let third = w / 3..(2 * w) / 3;
        let row = &mut self.row;
        row.clear();
        row.extend(third.clone().map(|x| f[x]));
        let ceiling = median(row).unwrap_or(d_max);
        let in_box = |x: usize| {
            bbox.is_some_and(|b| {
                let u = (x as f32 + 0.5) / w as f32;
                u >= b[0] && u <= b[2] && b[3] >= 1.0 - 0.5 / h as f32
            })
        };
        row.clear();
        row.extend(third.filter(|&x| !in_box(x)).map(|x| f[(h - 1) * w + x]));
        let floor = median(row);
        let band = |x0: usize, x1: usize| {
            let mut m = u8::MAX;
            for y in (2 * h) / 5..(3 * h) / 5 {
                for &v in &f[y * w + x0..y * w + x1] {
                    m = m.min(v);
                }
            }
            to_m(m)
        };
        (ceiling, floor, band(0, w / 4), band((3 * w) / 4, w))
    }

    /// The `pass_under` follower. Above the person's head it cannot be walked
    /// into: when they turn back it hovers, they pass beneath, and it turns
    /// toward the side it last saw them until they are in view again.
    /// Altitude comes first (climb or descend in place toward
    /// `ceiling_depth`), then walls beside it, then steering, then speed.
    fn act_pass_under(&mut self, obs: &Observation, info: &StepInfo) -> usize {
        let bbox = info.detection.as_ref().map(|d| d.bbox);
        let (ceiling, floor, left, right) = self.clearances(obs, bbox);
        let c = &self.cfg;
        // Too high above the floor counts as too near the ceiling.
        let too_high = c.floor_depth > 0.0 && floor.is_some_and(|d| d > c.floor_depth + 0.15);
        let low_enough = c.floor_depth <= 0.0 || floor.is_some_and(|d| d < c.floor_depth - 0.15);
        let cmd = |forward: f32, vertical: f32, yaw_deg: f32| VelocityCommand {
            forward,
            vertical,
            yaw_rate: yaw_deg.to_radians(),
        };
        // Dead band of 0.15 m around the wanted depth, so it does not
        // climb and sink on alternate steps.
        let vertical = if ceiling < c.ceiling_depth - 0.15 || too_high {
            0.5
        } else if ceiling > c.ceiling_depth + 0.15 && low_enough {
            -0.5
        } else {
            0.0
        };
        let want = match &info.detection {
            Some(d) => {
                let ex = d.centre().0 - 0.5;
                self.last_side = if ex >= 0.0 { 1.0 } else { -1.0 };
                let near = d.bbox[3] - d.bbox[1] > c.hover_box_height;
                let far = d.bbox[3] - d.bbox[1] < c.cruise_box_height;
                if vertical != 0.0 {
                    cmd(if near { 0.0 } else { 1.0 }, vertical, 0.0)
                } else if !near && left.min(right) < c.side_clearance {
                    cmd(1.0, 0.0, if left < right { 30.0 } else { -30.0 })
                } else if ex.abs() > c.yaw_deadband {
                    if near {
                        cmd(0.25, 0.0, 60.0 * ex.signum())
                    } else {
                        cmd(1.0, 0.0, 30.0 * ex.signum())
                    }
                } else if near {
                    cmd(0.0, 0.0, 0.0)
                } else {
                    cmd(if far { 2.0 } else { 1.0 }, 0.0, 0.0)
                }
            }
            None if vertical != 0.0 => cmd(0.0, vertical, 0.0),
            None => cmd(0.25, 0.0, 60.0 * self.last_side),
        };
        self.nearest_action(want)
    }

    fn nearest_action(&self, want: VelocityCommand) -> usize {
        let cost = |c: &VelocityCommand| {
            (c.forward - want.forward).powi(2)
                + ((c.yaw_rate - want.yaw_rate) / 30f32.to_radians()).powi(2)
                + ((c.vertical - want.vertical) / 0.5).powi(2)
        };
        (0..self.commands.len())
            .min_by(|&a, &b| cost(&self.commands[a]).total_cmp(&cost(&self.commands[b])))
            .unwrap_or(0)
    }
}

impl Policy for ServoPolicy {
    fn name(&self) -> String {
        "servo".into()
    }
    fn reset(&mut self, _seed: u64) {
        self.last_side = 1.0;
    }
    fn act(&mut self, obs: &Observation, info: &StepInfo) -> usize {
        if self.cfg.pass_under && self.can_climb_in_place {
            return self.act_pass_under(obs, info);
        }
        let c = &self.cfg;
        let bbox = info.detection.as_ref().map(|d| d.bbox);
        let (left, ahead, right) = self.depth_ahead(obs, bbox);
        let open_side = if left > right { -1.0 } else { 1.0 };
        let want = match &info.detection {
            Some(d) => {
                let (cx, cy) = d.centre();
                let (ex, ey) = (cx - 0.5, cy - 0.5);
                self.last_side = if ex >= 0.0 { 1.0 } else { -1.0 };
                let box_h = d.bbox[3] - d.bbox[1];
                let steer = (c.yaw_gain * ex).clamp(-30.0, 30.0);
                // With backward actions: back away from a person about to
                // walk into the drone, hold still near them, keep them centred.
                // Without (the article's table every action moves forward, so
                // the drone cannot hold still): close to the person it weaves
                // at the slowest speed, and when the person is about to walk
                // into it, it turns away.
                let (forward, yaw) = if self.can_back && box_h > c.too_close_box_height {
                    (-1.0, steer)
                } else if self.can_back && box_h > c.near_box_height {
                    (0.0, steer)
                } else if box_h > c.too_close_box_height {
                    let away = if ex.abs() < 0.05 {
                        open_side
                    } else {
                        -ex.signum()
                    };
                    (0.25, 60.0 * away)
                } else if box_h > c.near_box_height || ahead < c.obstacle_distance {
                    (0.25, 60.0 * self.last_side)
                } else if box_h > c.far_box_height {
                    (1.0, steer)
                } else {
                    (2.0, steer)
                };
                // The box centre sits at the person's waist; steer altitude
                // only for large offsets so the drone does not sink to it.
                let vertical = if ey > c.vertical_deadband {
                    0.5
                } else if ey < -c.vertical_deadband {
                    -0.5
                } else {
                    0.0
                };
                VelocityCommand {
                    forward,
                    vertical,
                    yaw_rate: f32::to_radians(yaw),
                }
            }
            None => {
                // Search: turn (slowly moving) toward where the person was,
                // or away from an obstacle ahead.
                let side = if ahead < c.obstacle_distance {
                    open_side
                } else {
                    self.last_side
                };
                VelocityCommand {
                    forward: 0.25,
                    vertical: 0.0,
                    yaw_rate: f32::to_radians(60.0 * side),
                }
            }
        };
        self.nearest_action(want)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A camera wider than any fixed scratch: the top row's median is taken
    /// over the whole centre third (an earlier version read only its first
    /// 512 pixels).
    #[test]
    fn the_ceiling_median_reads_the_whole_centre_third_of_a_wide_row() {
        let (w, h) = (3000, 4);
        let mut data = vec![255u8; w * h];
        // Centre third = pixels 1000..2000 of the top row: 400 read 10,
        // then 600 read 200. Its median is 200; the median of its first 512
        // alone (400 of them 10) would be 10.
        for (i, v) in data[1000..2000].iter_mut().enumerate() {
            *v = if i < 400 { 10 } else { 200 };
        }
        let obs = Observation {
            stack: 1,
            height: h,
            width: w,
            data,
        };
        let mut servo = ServoPolicy::new(ServoConfig::default(), Vec::new(), 25.5);
        let (ceiling, ..) = servo.clearances(&obs, None);
        assert_eq!(ceiling, 20.0, "median 200 of 255 at d_max 25.5 m");
    }
}
