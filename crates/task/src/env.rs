//! The `Env`: Gymnasium's `reset`/`step` contract over any [`Simulator`].
//!
//! `reset(seed)` -> `(obs, info)`; `step(action)` -> `(obs, reward,
//! terminated, truncated, info)`. A collision *terminates* (the learner does
//! not bootstrap); the step limit *truncates* (it does).

use crate::config::{ConfigError, TaskConfig};
use crate::detector::{DetectError, Detection, Detector};
use crate::observation::{Observation, ObservationSpace, StateEncoder};
use crate::reward::{centring_error, reward, StepOutcome};
use skyfollow_sim::{Frame, Image, ImageType, Pose, SimError, Simulator, Truth, VelocityCommand};

/// The seed of episode `episode` of a sequence seeded `seed` (a SplitMix64
/// mix, so sequences with nearby seeds do not share episodes): the
/// trainer's training episodes, and the Python env's unseeded resets.
pub fn episode_seed(seed: u64, episode: u64) -> u64 {
    let mut z = seed
        .wrapping_add(episode.wrapping_mul(0x9e37_79b9_7f4a_7c15))
        .wrapping_add(0x632b_e59b_d9b4_e019);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// What `step` and `reset` report besides the observation.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepInfo {
    /// Steps taken in this episode.
    pub step: usize,
    /// The person's box, when detected.
    pub detection: Option<Detection>,
    /// `l`: distance of the box centre from the image centre (normalised),
    /// when detected.
    pub centring_error: Option<f32>,
    /// Ground-truth horizontal distance drone–person, metres, when the
    /// backend knows the person's pose.
    pub person_distance: Option<f32>,
    pub collided: bool,
    /// The collision was with the person (the backend names the object hit
    /// by its segmentation id; false when it cannot tell).
    pub collided_with_person: bool,
    pub drone: Pose,
    pub person: Option<Pose>,
    /// The velocity command held on this step (zero after reset).
    pub command: VelocityCommand,
    /// The simulator's truth (world, motion), when the backend has it:
    /// for the privileged planner only.
    pub truth: Option<Truth>,
}

impl StepInfo {
    pub fn detected(&self) -> bool {
        self.detection.is_some()
    }
}

/// One `step`'s result.
#[derive(Clone, Debug)]
pub struct Step {
    pub obs: Observation,
    pub reward: f32,
    pub terminated: bool,
    pub truncated: bool,
    pub info: StepInfo,
}

#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error(transparent)]
    Detect(#[from] DetectError),
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("action {action} is out of range: the action space has {n} actions (0..{n})")]
    BadAction { action: usize, n: usize },
    #[error("step() called on a finished episode: call reset() first")]
    EpisodeOver,
    #[error("the backend returned no DepthPerspective image")]
    NoDepth,
}

/// The follow task over a backend `S` with a detector `D`.
pub struct FollowEnv<S, D> {
    sim: S,
    detector: D,
    cfg: TaskConfig,
    commands: Vec<VelocityCommand>,
    encoder: StateEncoder,
    requests: Vec<ImageType>,
    step: usize,
    done: bool,
    was_detected: bool,
    last_frame: Frame,
}

/// The frame's depth image, which every observation is encoded from.
fn depth_of(frame: &Frame) -> Result<&Image<f32>, EnvError> {
    frame.depth_perspective.as_ref().ok_or(EnvError::NoDepth)
}

impl<S: Simulator, D: Detector> FollowEnv<S, D> {
    pub fn new(sim: S, detector: D, cfg: TaskConfig) -> Result<Self, EnvError> {
        cfg.validate()?;
        let commands = cfg
            .actions
            .iter()
            .map(|a| VelocityCommand {
                forward: a.forward,
                vertical: a.vertical,
                yaw_rate: a.yaw_rate_deg.to_radians(),
            })
            .collect();
        let mut requests = vec![ImageType::DepthPerspective];
        for &r in detector.required_images() {
            if !requests.contains(&r) {
                requests.push(r);
            }
        }
        Ok(Self {
            encoder: StateEncoder::new(cfg.observation.clone())
                .with_fov_h(sim.camera().fov_h)
                .with_period(cfg.control_period),
            sim,
            detector,
            commands,
            requests,
            cfg,
            step: 0,
            done: true,
            was_detected: false,
            last_frame: Frame::default(),
        })
    }

    /// `Discrete(n)`: the number of actions.
    pub fn action_count(&self) -> usize {
        self.commands.len()
    }
    pub fn observation_space(&self) -> ObservationSpace {
        self.encoder.space()
    }
    pub fn config(&self) -> &TaskConfig {
        &self.cfg
    }
    /// The velocity command of an action.
    pub fn command(&self, action: usize) -> Option<VelocityCommand> {
        self.commands.get(action).copied()
    }
    pub fn sim(&self) -> &S {
        &self.sim
    }
    pub fn sim_mut(&mut self) -> &mut S {
        &mut self.sim
    }
    /// The last frame the backend rendered (for recordings and debugging).
    pub fn last_frame(&self) -> &Frame {
        &self.last_frame
    }

    /// Starts an episode: backend reset + takeoff, fresh frame stack.
    pub fn reset(&mut self, seed: u64) -> Result<(Observation, StepInfo), EnvError> {
        self.sim.reset(seed)?;
        self.sim.takeoff()?;
        self.detector.reset(seed);
        self.step = 0;
        self.done = false;
        let (detection, info) = self.observe(VelocityCommand::default())?;
        let obs = self.encoder.reset(
            depth_of(&self.last_frame)?,
            detection.as_ref(),
            &self.last_frame.vehicle,
        );
        self.was_detected = info.detected();
        Ok((obs, info))
    }

    /// Holds the action's command for one control period.
    pub fn step(&mut self, action: usize) -> Result<Step, EnvError> {
        if self.done {
            return Err(EnvError::EpisodeOver);
        }
        let command = self.command(action).ok_or(EnvError::BadAction {
            action,
            n: self.commands.len(),
        })?;
        self.sim.apply(command, self.cfg.control_period)?;
        self.step += 1;
        let (detection, info) = self.observe(command)?;
        let obs = self.encoder.push(
            depth_of(&self.last_frame)?,
            detection.as_ref(),
            &self.last_frame.vehicle,
        );
        let r = reward(
            &self.cfg.reward,
            &StepOutcome {
                collided: info.collided,
                detection: detection.as_ref(),
                was_detected: self.was_detected,
                command,
                dt: self.cfg.control_period,
            },
        );
        self.was_detected = info.detected();
        let terminated = info.collided;
        let truncated = !terminated && self.step >= self.cfg.max_steps;
        self.done = terminated || truncated;
        Ok(Step {
            obs,
            reward: r,
            terminated,
            truncated,
            info,
        })
    }

    fn observe(
        &mut self,
        command: VelocityCommand,
    ) -> Result<(Option<Detection>, StepInfo), EnvError> {
        self.last_frame = self.sim.capture(&self.requests)?;
        let f = &self.last_frame;
        let detection = self
            .detector
            .detect(f)?
            .into_iter()
            .filter(|d| d.class == "person")
            .max_by(|a, b| a.score.total_cmp(&b.score));
        let drone = f.vehicle.pose;
        let person_distance = f.person_distance();
        let info = StepInfo {
            step: self.step,
            centring_error: detection.as_ref().map(centring_error),
            detection: detection.clone(),
            person_distance,
            collided: f.collision.has_collided,
            collided_with_person: f.collision.has_collided
                && f.person_id.is_some_and(|id| id == f.collision.object_id),
            drone,
            person: f.person,
            command,
            truth: f.truth.clone(),
        };
        Ok((detection, info))
    }
}
