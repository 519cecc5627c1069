//! The walking person: follows the world's route with per-seed speed,
//! pauses and detours, turning at a bounded rate, feet on the stair's steps.
//! Its body is five capsules (legs, torso, arms) and a sphere (head), about
//! 1.75 m tall, dressed in the Scene image as a person is (hair, a
//! short-sleeved shirt over bare forearms, trousers, dark shoes; see
//! [`Person::tones`]) so that a CNN trained on photographs finds it.

use crate::api::Pose;
use crate::drone::wrap_angle;
use crate::figure::{Figure, FigurePart, FigureStyle, Prim, PARTS};
use crate::geometry::{Capsule, Shape, Sphere};
use crate::world::{RouteMode, World};
use glam::{Vec2, Vec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Distance to a waypoint at which the person heads for the next one.
const ARRIVE_RADIUS: f32 = 0.25;
/// Stride length of one full gait cycle, metres.
const STRIDE: f32 = 1.4;
/// Top of the head, metres above the feet.
pub const HEIGHT: f32 = 1.75;

/// What a body part wears: picks its colour in the Scene image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Part {
    Skin,
    Shirt,
    Trousers,
    Hair,
    Shoes,
}

/// Hair colour (dark brown), the same in every world.
pub const HAIR: [u8; 3] = [58, 40, 28];
/// Shoe colour (near black).
pub const SHOES: [u8; 3] = [30, 28, 30];

/// A body part's second colour: on the side of the plane through `point`
/// that `normal` points to, the part wears `part` instead of its own.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PartTone {
    pub point: Vec3,
    pub normal: Vec3,
    pub part: Part,
}

/// The person's walking state. All randomness comes from the seed given to
/// [`Person::new`].
#[derive(Clone, Debug)]
pub struct Person {
    rng: ChaCha8Rng,
    /// Feet position on the floor plan.
    pub xy: Vec2,
    /// Height of the ground under the feet, metres above the floor.
    pub ground: f32,
    pub yaw: f32,
    /// This episode's walking speed, m/s.
    pub speed: f32,
    /// Index of the waypoint walked to.
    target: usize,
    /// +1 or -1 along the waypoint list (ping-pong).
    direction: i32,
    /// Offset of the current target from its waypoint (the detour).
    offset: Vec2,
    pause_left: f32,
    /// Gait phase, radians.
    phase: f32,
    /// How far the drawn figure swings its limbs, 0 (standing) to 1
    /// (walking at this episode's speed): follows the walked speed over
    /// about 0.25 s, so the figure stands while the person pauses.
    gait: f32,
}

impl Person {
    /// Places the person at a seeded point of the route, heading along it.
    pub fn new(world: &World, seed: u64) -> Person {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed_9e50_0000_0001);
        let spec = &world.person;
        let speed = rng.gen_range(spec.speed[0]..=spec.speed[1]);
        let pts = &world.route.waypoints;
        let n = pts.len();
        let segments = match world.route.mode {
            RouteMode::Loop => n,
            RouteMode::PingPong => n - 1,
        };
        let seg = rng.gen_range(0..segments);
        let f = rng.gen_range(0.1f32..0.9);
        let mut direction = 1;
        let (mut from, mut to) = (seg, (seg + 1) % n);
        if world.route.mode == RouteMode::PingPong && rng.gen_bool(0.5) {
            std::mem::swap(&mut from, &mut to);
            direction = -1;
        }
        let xy = pts[from].lerp(pts[to], f);
        let d = pts[to] - xy;
        Person {
            rng,
            xy,
            ground: world.ground_height(xy.x, xy.y),
            yaw: d.y.atan2(d.x),
            speed,
            target: to,
            direction,
            offset: Vec2::ZERO,
            pause_left: 0.0,
            phase: 0.0,
            gait: 0.0,
        }
    }

    /// Feet position (NED) and heading.
    pub fn pose(&self) -> Pose {
        Pose {
            position: self.xy.extend(-self.ground),
            yaw: self.yaw,
            pitch: 0.0,
            roll: 0.0,
        }
    }

    /// Whether the person is standing at a waypoint.
    pub fn paused(&self) -> bool {
        self.pause_left > 0.0
    }

    /// Upper bound on how fast any point of the body moves relative to the
    /// feet, m/s: leg and arm swing (at most 0.25 m of swing over a stride
    /// phase turning at `2 pi speed / STRIDE`) plus turning (no body point is
    /// more than 0.4 m from the vertical axis).
    pub fn limb_speed_bound(&self, world: &World) -> f32 {
        0.25 * std::f32::consts::TAU * self.speed / STRIDE + 0.4 * world.person.turn_rate
    }

    /// Walks for `dt` seconds.
    pub fn step(&mut self, world: &World, dt: f32) {
        if self.pause_left > 0.0 {
            self.pause_left -= dt;
            self.settle_gait(0.0, dt);
            return;
        }
        let goal = world.route.waypoints[self.target] + self.offset;
        let to_goal = goal - self.xy;
        if to_goal.length() < ARRIVE_RADIUS {
            self.next_target(world);
            return;
        }
        let want = to_goal.y.atan2(to_goal.x);
        let max_turn = world.person.turn_rate * dt;
        let err = wrap_angle(want - self.yaw);
        self.yaw = wrap_angle(self.yaw + err.clamp(-max_turn, max_turn));
        // Slow down while facing away from the goal: turns happen nearly in
        // place, so the walked path stays close to the route.
        let facing = wrap_angle(want - self.yaw).cos().max(0.0);
        let v = self.speed * facing * facing;
        let step = v * dt;
        self.xy += Vec2::from_angle(self.yaw) * step;
        self.phase = (self.phase + step / STRIDE * std::f32::consts::TAU) % std::f32::consts::TAU;
        self.ground = world.ground_height(self.xy.x, self.xy.y);
        self.settle_gait(v / self.speed, dt);
    }

    fn settle_gait(&mut self, target: f32, dt: f32) {
        self.gait += (target.clamp(0.0, 1.0) - self.gait) * (dt / 0.25).min(1.0);
    }

    /// Gait phase (radians, advancing 2 pi per 1.4 m walked) and swing
    /// amplitude (0 standing, 1 walking).
    pub fn gait(&self) -> (f32, f32) {
        (self.phase, self.gait)
    }

    fn next_target(&mut self, world: &World) {
        let n = world.route.waypoints.len();
        match world.route.mode {
            RouteMode::Loop => self.target = (self.target + 1) % n,
            RouteMode::PingPong => {
                let next = self.target as i32 + self.direction;
                if next < 0 || next >= n as i32 {
                    self.direction = -self.direction;
                }
                self.target = (self.target as i32 + self.direction) as usize;
            }
        }
        let spec = &world.person;
        let d = spec.detour;
        self.offset = if d > 0.0 {
            Vec2::new(self.rng.gen_range(-d..=d), self.rng.gen_range(-d..=d)).clamp_length_max(d)
        } else {
            Vec2::ZERO
        };
        if self.rng.gen_bool(spec.pause_probability as f64) {
            self.pause_left = self
                .rng
                .gen_range(spec.pause_duration[0]..=spec.pause_duration[1]);
        }
    }

    /// The body's solids (legs, torso, arms, head) and what each wears.
    pub fn body(&self) -> [(Shape, Part); 6] {
        let BodyFrame { at, swing, .. } = self.frame();
        let capsule = |a: Vec3, b: Vec3, radius: f32| Shape::Capsule(Capsule { a, b, radius });
        [
            (
                capsule(at(0.9, -0.1, 0.0), at(0.08, -0.1, 0.25 * swing), 0.08),
                Part::Trousers,
            ),
            (
                capsule(at(0.9, 0.1, 0.0), at(0.08, 0.1, -0.25 * swing), 0.08),
                Part::Trousers,
            ),
            (
                capsule(at(0.95, 0.0, 0.0), at(1.38, 0.0, 0.0), 0.17),
                Part::Shirt,
            ),
            (
                capsule(at(1.42, -0.23, 0.0), at(0.8, -0.25, -0.2 * swing), 0.05),
                Part::Skin,
            ),
            (
                capsule(at(1.42, 0.23, 0.0), at(0.8, 0.25, 0.2 * swing), 0.05),
                Part::Skin,
            ),
            (
                Shape::Sphere(Sphere {
                    center: at(1.64, 0.0, 0.0),
                    radius: 0.11,
                }),
                Part::Skin,
            ),
        ]
    }

    /// The second colour of each part of [`Person::body`], in the same
    /// order: shoes below the ankles, shirt sleeves down to the elbows
    /// (skin below), hair over the top and back of the head (the face
    /// forward). Colour only: the solids, and so depth, segmentation and
    /// collisions, are [`Person::body`]'s alone. A plain capsule figure in
    /// one colour per part was found by SSDLite in 9 of 40 Scene frames
    /// (issue 17); a photo-trained detector keys on the head and limbs.
    /// Dressed so, SSDLite still finds it in only about one frame in five
    /// within 8 m (docs/detectors.md): the shapes, not the colours, are
    /// what is left to make more person-like.
    pub fn tones(&self) -> [Option<PartTone>; 6] {
        let BodyFrame {
            at, up, fwd, swing, ..
        } = self.frame();
        let tone = |point: Vec3, normal: Vec3, part: Part| {
            Some(PartTone {
                point,
                normal: normal.normalize(),
                part,
            })
        };
        // Sleeves: the half of the arm nearer the shoulder, cut square to it.
        let sleeve = |shoulder: f32, hand: f32, ahead: f32| {
            let (shoulder, hand) = (at(1.42, shoulder, 0.0), at(0.8, hand, ahead));
            tone(shoulder.lerp(hand, 0.45), shoulder - hand, Part::Shirt)
        };
        [
            tone(at(0.15, 0.0, 0.0), -up, Part::Shoes),
            tone(at(0.15, 0.0, 0.0), -up, Part::Shoes),
            None,
            sleeve(-0.23, -0.25, -0.2 * swing),
            sleeve(0.23, 0.25, 0.2 * swing),
            // Hair above a plane through the head tilted back: the crown
            // and the back of the head, with the face below it in front.
            tone(at(1.65, 0.0, 0.0), up * 0.6 - fwd * 0.8, Part::Hair),
        ]
    }

    /// The body's axes at its feet, and where its parts attach.
    fn frame(&self) -> BodyFrame<impl Fn(f32, f32, f32) -> Vec3> {
        let feet = self.xy.extend(-self.ground);
        let fwd = Vec2::from_angle(self.yaw).extend(0.0);
        let right = Vec3::new(-fwd.y, fwd.x, 0.0);
        let up = Vec3::NEG_Z;
        BodyFrame {
            at: move |h: f32, side: f32, ahead: f32| feet + up * h + right * side + fwd * ahead,
            up,
            fwd,
            swing: self.phase.sin(),
        }
    }
}

/// Segment lengths and radii of the drawn figure, metres (a 1.75 m adult:
/// head 0.233 m, 1/7.5 of the height; shoulders 0.38 m apart, hips 0.18 m).
mod build {
    pub const THIGH: f32 = 0.44;
    pub const SHIN: f32 = 0.40;
    pub const ANKLE: f32 = 0.08;
    pub const UPPER_ARM: f32 = 0.29;
    pub const FOREARM: f32 = 0.25;
    pub const HIP_SIDE: f32 = 0.09;
    pub const SHOULDER_SIDE: f32 = 0.19;
    /// Shoulder joints above the hip joints.
    pub const SHOULDER_ABOVE_HIP: f32 = 0.52;
    /// Hip swing, shoulder swing (radians) at full gait.
    pub const HIP_SWING: f32 = 0.35;
    pub const SHOULDER_SWING: f32 = 0.35;
    /// Knee flexion standing, and added at mid-swing.
    pub const KNEE_STAND: f32 = 0.05;
    pub const KNEE_SWING: f32 = 0.7;
    /// Elbow flexion standing, and added with the arm forward.
    pub const ELBOW_STAND: f32 = 0.2;
    pub const ELBOW_SWING: f32 = 0.5;
    /// Arms held out from the body (radians): a gap between arm and torso.
    pub const ABDUCTION: f32 = 0.12;
    pub const HEAD_RADII: [f32; 3] = [0.078, 0.098, 0.1165];
}

impl Person {
    /// The figure the camera draws (depth, segmentation and Scene), posed
    /// by the gait in `style` (standing still without it).
    pub fn figure(&self, style: FigureStyle) -> Figure {
        use build::*;
        let feet = self.xy.extend(-self.ground);
        let fwd = Vec2::from_angle(self.yaw).extend(0.0);
        let right = Vec3::new(-fwd.y, fwd.x, 0.0);
        let up = Vec3::NEG_Z;
        let (phase, amp) = if style.gait() {
            (self.phase, self.gait)
        } else {
            (0.0, 0.0)
        };
        // Direction of a limb swung forward by `pitch` and out by `out`.
        let limb = |pitch: f32, out: f32, side: f32| {
            (fwd * pitch.sin() - up * pitch.cos()) * out.cos() + right * (side * out.sin())
        };
        // Legs: side +1 right, -1 left, half a cycle apart (the left leg
        // forward when sin(phase) > 0, as in `body`).
        let leg = |side: f32| {
            let ph = if side < 0.0 {
                phase
            } else {
                phase + std::f32::consts::PI
            };
            let hip = HIP_SWING * amp * ph.sin();
            let knee = KNEE_STAND + KNEE_SWING * amp * ph.cos().max(0.0).powi(2);
            (hip, hip - knee, ph)
        };
        let legs = [leg(1.0), leg(-1.0)];
        // The pelvis sits so that the lower foot stands on the ground.
        let hip_h = ANKLE
            + legs
                .iter()
                .map(|&(th, ts, _)| THIGH * th.cos() + SHIN * ts.cos())
                .fold(0.0f32, f32::max);
        let at = |h: f32, side: f32, ahead: f32| feet + up * h + right * side + fwd * ahead;
        let cone = |a: Vec3, b: Vec3, ra: f32, rb: f32| Prim::Cone { a, b, ra, rb };
        let ellipsoid = |c: Vec3, radii: [f32; 3]| Prim::Ellipsoid {
            c,
            axes: [right, fwd, up],
            radii: Vec3::from_array(radii),
        };
        let part = |prim: Prim, part: Part| FigurePart {
            prim,
            part,
            tone: None,
        };
        let toned = |prim: Prim, part: Part, point: Vec3, normal: Vec3, second: Part| FigurePart {
            prim,
            part,
            tone: Some(PartTone {
                point,
                normal: normal.normalize(),
                part: second,
            }),
        };
        let sh_h = hip_h + SHOULDER_ABOVE_HIP;
        let head_c = at(hip_h + 0.715, 0.0, 0.01);
        let mut parts = Vec::with_capacity(PARTS);
        parts.push(part(
            ellipsoid(at(hip_h + 0.03, 0.0, 0.0), [0.165, 0.11, 0.13]),
            Part::Trousers,
        ));
        parts.push(part(
            ellipsoid(at(hip_h + 0.22, 0.0, 0.0), [0.15, 0.10, 0.16]),
            Part::Shirt,
        ));
        parts.push(part(
            ellipsoid(at(hip_h + 0.40, 0.0, 0.0), [0.175, 0.115, 0.17]),
            Part::Shirt,
        ));
        parts.push(part(
            cone(
                at(hip_h + 0.54, 0.0, 0.0),
                at(hip_h + 0.64, 0.0, 0.01),
                0.055,
                0.05,
            ),
            Part::Skin,
        ));
        // Hair over the crown and the back of the head; the face forward.
        parts.push(toned(
            ellipsoid(head_c, HEAD_RADII),
            Part::Skin,
            head_c + up * 0.03,
            up * 0.5 - fwd * 0.87,
            Part::Hair,
        ));
        for (k, side) in [1.0f32, -1.0].into_iter().enumerate() {
            // Arms swing against the leg of their side.
            let ph = legs[k].2;
            let swing = -SHOULDER_SWING * amp * ph.sin();
            let elbow_flex = ELBOW_STAND + ELBOW_SWING * amp * (-ph.sin()).max(0.0);
            let shoulder = at(sh_h, side * SHOULDER_SIDE, 0.0);
            let upper = limb(swing, ABDUCTION, side);
            let elbow = shoulder + upper * UPPER_ARM;
            let lower = limb(swing + elbow_flex, ABDUCTION * 0.6, side);
            let wrist = elbow + lower * FOREARM;
            parts.push(part(
                cone(at(sh_h + 0.03, side * 0.06, 0.0), shoulder, 0.06, 0.056),
                Part::Shirt,
            ));
            // Short sleeves: skin below the upper arm's middle.
            parts.push(toned(
                cone(shoulder, elbow, 0.055, 0.042),
                Part::Shirt,
                shoulder + upper * (UPPER_ARM * 0.55),
                upper,
                Part::Skin,
            ));
            parts.push(part(cone(elbow, wrist, 0.040, 0.031), Part::Skin));
            parts.push(part(
                cone(wrist + lower * 0.02, wrist + lower * 0.10, 0.037, 0.032),
                Part::Skin,
            ));
        }
        for (k, side) in [1.0f32, -1.0].into_iter().enumerate() {
            let (thigh_pitch, shin_pitch, _) = legs[k];
            let hip = at(hip_h, side * HIP_SIDE, 0.0);
            let knee = hip + limb(thigh_pitch, 0.0, side) * THIGH;
            let shin = limb(shin_pitch, 0.0, side);
            let ankle = knee + shin * SHIN;
            // The foot at a right angle to the shin, forward.
            let foot = limb(shin_pitch + std::f32::consts::FRAC_PI_2, 0.0, side);
            parts.push(part(cone(hip, knee, 0.080, 0.056), Part::Trousers));
            parts.push(part(cone(knee, ankle, 0.052, 0.040), Part::Trousers));
            parts.push(part(
                cone(
                    ankle + shin * 0.015 - foot * 0.035,
                    ankle + shin * 0.03 + foot * 0.15,
                    0.045,
                    0.038,
                ),
                Part::Shoes,
            ));
        }
        Figure {
            parts: parts.try_into().expect("PARTS solids"),
            feet,
            style,
            palette: [[128; 3]; 5],
        }
    }
}

/// [`Person::frame`]: `at(height, side, ahead)` is a point of the body
/// (metres above the feet, to the right, forward), `swing` the gait's arm
/// and leg swing in [-1, 1].
struct BodyFrame<F> {
    at: F,
    up: Vec3,
    fwd: Vec3,
    swing: f32,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn walks_at_the_drawn_speed_within_range() {
        let w = World::load("hallway").unwrap();
        for seed in 0..20 {
            let p = Person::new(&w, seed);
            assert!(p.speed >= 1.0 && p.speed <= 1.4, "{}", p.speed);
        }
        let speeds: Vec<f32> = (0..5).map(|s| Person::new(&w, s).speed).collect();
        assert!(
            speeds.windows(2).any(|p| p[0] != p[1]),
            "speed varies per seed"
        );
    }

    #[test]
    fn hallway_person_reaches_both_ends() {
        let w = World::load("hallway").unwrap();
        let mut p = Person::new(&w, 3);
        let (mut lo, mut hi) = (f32::MAX, f32::MIN);
        for _ in 0..(200.0 / 0.01) as usize {
            p.step(&w, 0.01);
            lo = lo.min(p.xy.x);
            hi = hi.max(p.xy.x);
        }
        assert!(lo < 3.0 && hi > 37.0, "walked x in [{lo}, {hi}]");
    }

    #[test]
    fn turn_rate_is_bounded() {
        let w = World::load("simple").unwrap();
        let mut p = Person::new(&w, 9);
        let dt = 0.01;
        for _ in 0..5000 {
            let before = p.yaw;
            p.step(&w, dt);
            assert!(wrap_angle(p.yaw - before).abs() <= w.person.turn_rate * dt + 1e-5);
        }
    }

    #[test]
    fn feet_follow_the_stair() {
        let w = World::load("simple").unwrap();
        let mut p = Person::new(&w, 1);
        let mut max_ground: f32 = 0.0;
        for _ in 0..(120.0 / 0.01) as usize {
            p.step(&w, 0.01);
            assert_eq!(p.ground, w.ground_height(p.xy.x, p.xy.y));
            max_ground = max_ground.max(p.ground);
            let top = p.body()[5].0;
            if let Shape::Sphere(s) = top {
                assert!((-(s.center.z - s.radius) - p.ground - HEIGHT).abs() < 1e-4);
            }
        }
        assert!(
            (max_ground - 0.68).abs() < 1e-5,
            "climbed to the platform: {max_ground}"
        );
    }
}
