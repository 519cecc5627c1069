//! The training loop, and the run directory it keeps.
//!
//! ```text
//! run_dir/
//!   config.toml                 the resolved config (what `--resume` reads)
//!   metrics.csv                 one row per episode
//!   evals.csv                   one row per greedy evaluation
//!   events.out.tfevents.*       TensorBoard scalars
//!   checkpoints/step-N/         agent (nets, optimizer, replay) + trainer.json
//!   checkpoints/latest          name of the newest complete checkpoint
//!   best.safetensors            best policy by evaluation follow rate (ties: return)
//!   final.safetensors           the policy at the end of the run
//!   summary.json                the final evaluation
//! ```
//!
//! Resume is exact: a checkpoint records the step counters, how far each log
//! had been written, and the actions of the episode in flight; resuming
//! cuts the logs back, reloads the agent (RNGs and, with `save_replay`, the
//! replay buffer) and replays the episode's actions in the deterministic
//! simulator to stand where the run stopped.

use crate::config::RunConfig;
use crate::metrics::{CsvLog, EpisodeRow, METRICS_HEADER};
use crate::policies::Greedy;
use crate::setup::{build_env, build_eval_env, Backend, Env};
use crate::tensorboard::EventWriter;
use anyhow::{bail, Context};
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use skyfollow_agent::{Agent, ObsShape};
use skyfollow_task::{EpisodeStats, EvalSummary, Guard, Observation, Policy, StepInfo};
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

/// How a call to [`start`] or [`resume`] runs.
#[derive(Default)]
pub struct TrainOptions<'a> {
    /// Stop (with a checkpoint) once this global step is reached, before the
    /// run's `total_steps` (tests; staged runs).
    pub stop_at: Option<u64>,
    /// Show a progress bar on stderr.
    pub progress: bool,
    /// Set by a Ctrl-C handler: stop at the next step with a checkpoint.
    pub interrupt: Option<&'a AtomicBool>,
    /// The backend to train against.
    pub backend: Backend,
}

/// What a call to [`start`] or [`resume`] did.
#[derive(Debug)]
pub struct TrainOutcome {
    pub run_dir: PathBuf,
    pub steps: u64,
    pub episodes: u64,
    /// Whether the run reached `total_steps` (else it stopped early and can resume).
    pub finished: bool,
    /// The final greedy evaluation, when finished.
    pub final_eval: Option<EvalSummary>,
}

/// The trainer's own counters, saved with each checkpoint (`trainer.json`).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct TrainerState {
    step: u64,
    episode: u64,
    /// Actions of the episode in flight (replayed on resume).
    episode_actions: Vec<u32>,
    loss_sum: f64,
    loss_count: u64,
    updates: u64,
    best_eval_return: Option<f64>,
    /// Follow rate of the evaluation that wrote `best.safetensors`.
    #[serde(default)]
    best_eval_follow_rate: Option<f64>,
    metrics_len: u64,
    evals_len: u64,
    events_file: String,
    events_len: u64,
}

/// The seed of training episode `episode` of a run seeded `seed` (now in
/// the task crate, which the Python bindings share it from).
pub use skyfollow_task::episode_seed;

impl TrainerState {
    /// Parses a checkpoint's `trainer.json` (`origin` names it) and checks
    /// it against the run it resumes, before anything acts on it: the
    /// episode in flight replays at most `max_steps` actions below
    /// `n_actions`, the events file is a file of the run directory (resume
    /// truncates it), and no log is cut back past its current length
    /// (`file_len` gives it for a file name in the run directory, `None`
    /// when missing); extending one would pad it with zeros.
    pub fn from_json(
        bytes: &[u8],
        origin: &Path,
        n_actions: usize,
        max_steps: usize,
        file_len: impl Fn(&str) -> Option<u64>,
    ) -> anyhow::Result<TrainerState> {
        let at = || format!("bad trainer state {}", origin.display());
        let st: TrainerState = serde_json::from_slice(bytes).with_context(at)?;
        let n = st.episode_actions.len();
        if n > max_steps {
            bail!(
                "{}: the episode in flight has {n} actions, more than task.max_steps = {max_steps}",
                at()
            );
        }
        if let Some(a) = st
            .episode_actions
            .iter()
            .find(|&&a| a as usize >= n_actions)
        {
            bail!(
                "{}: action {a} of the episode in flight: expected below {n_actions}",
                at()
            );
        }
        let plain = Path::new(&st.events_file).file_name() == Some(st.events_file.as_ref());
        if !plain || st.events_file.contains(['/', '\\']) {
            bail!(
                "{}: events_file {:?}: expected the name of a file in the run directory",
                at(),
                st.events_file
            );
        }
        for (name, len) in [
            ("metrics.csv", st.metrics_len),
            ("evals.csv", st.evals_len),
            (st.events_file.as_str(), st.events_len),
        ] {
            match file_len(name) {
                None => bail!("{}: the run directory has no {name}", at()),
                Some(have) if len > have => bail!(
                    "{}: {name} was {len} bytes at the checkpoint, but is {have} bytes now",
                    at()
                ),
                Some(_) => {}
            }
        }
        Ok(st)
    }
}

const EVALS_HEADER: [&str; 13] = [
    "follow_rate",
    "policy",
    "episodes",
    "seed",
    "mean_return",
    "std_return",
    "mean_length",
    "collision_rate",
    "person_collision_rate",
    "world_collision_rate",
    "tracking_rate",
    "mean_centring_error",
    "mean_follow_distance",
];

/// Starts a new run in `run_dir` (which must not hold one already).
pub fn start(run_dir: &Path, cfg: RunConfig, opts: TrainOptions) -> anyhow::Result<TrainOutcome> {
    cfg.validate()?;
    if run_dir.join("config.toml").exists() {
        bail!("{} already holds a run: resume it with `skyfollow train --resume {}` or pick another --run-dir", run_dir.display(), run_dir.display());
    }
    // The env and the teacher are built before anything is written, so a
    // config they refuse leaves no half-made run directory behind.
    let env = build_env(&cfg, &opts.backend)?;
    if !cfg.train.teacher.is_empty() {
        crate::policies::build_policy(&cfg.train.teacher, &cfg, &env)
            .with_context(|| format!("cannot build the teacher {:?}", cfg.train.teacher))?;
    }
    std::fs::create_dir_all(run_dir.join("checkpoints"))
        .with_context(|| format!("cannot create {}", run_dir.display()))?;
    atomic_write(&run_dir.join("config.toml"), cfg.to_toml().as_bytes())?;
    let agent = new_agent(&cfg, &env)?;
    let events = EventWriter::create(run_dir, now_secs() as u64)?;
    let state = TrainerState {
        events_file: events
            .path()
            .file_name()
            .unwrap()
            .to_string_lossy()
            .into_owned(),
        ..Default::default()
    };
    let logs = Logs {
        metrics: CsvLog::create(&run_dir.join("metrics.csv"), &METRICS_HEADER)?,
        evals: CsvLog::create(&run_dir.join("evals.csv"), &EVALS_HEADER)?,
        events,
    };
    Trainer::new(run_dir, cfg, env, agent, state, logs).run(opts, false)
}

/// Continues the run in `run_dir` from its newest checkpoint.
pub fn resume(run_dir: &Path, opts: TrainOptions) -> anyhow::Result<TrainOutcome> {
    let cfg = RunConfig::load(&run_dir.join("config.toml"))
        .with_context(|| format!("{} is not a run directory", run_dir.display()))?;
    let ckpts = run_dir.join("checkpoints");
    let latest = std::fs::read_to_string(ckpts.join("latest")).with_context(|| {
        format!(
            "{} has no checkpoint yet: start it again",
            run_dir.display()
        )
    })?;
    let ckpt = ckpts.join(latest.trim());
    let env = build_env(&cfg, &opts.backend)?;
    let trainer = ckpt.join("trainer.json");
    let bytes =
        std::fs::read(&trainer).with_context(|| format!("cannot read {}", trainer.display()))?;
    let state = TrainerState::from_json(
        &bytes,
        &trainer,
        env.action_count(),
        cfg.task.max_steps,
        |name| std::fs::metadata(run_dir.join(name)).ok().map(|m| m.len()),
    )?;
    let mut agent = new_agent(&cfg, &env)?;
    agent
        .load_checkpoint(&ckpt)
        .with_context(|| format!("cannot load checkpoint {}", ckpt.display()))?;
    if !cfg.agent.save_replay {
        eprintln!("note: save_replay = false: the replay buffer was not saved, so this resume is not exact");
    }
    let logs = Logs {
        metrics: CsvLog::reopen(&run_dir.join("metrics.csv"), state.metrics_len)?,
        evals: CsvLog::reopen(&run_dir.join("evals.csv"), state.evals_len)?,
        events: EventWriter::reopen(&run_dir.join(&state.events_file), state.events_len)?,
    };
    Trainer::new(run_dir, cfg, env, agent, state, logs).run(opts, true)
}

/// Sets the run in `run_dir` to end at `total_steps` instead of its
/// config's, before a [`resume`]: a run that stopped (or finished) can go
/// on. Schedules given as a share of the run (epsilon's decay, the
/// convergence strategy's phase) become shares of the new total from the
/// resumed step on, so extend a run past its schedules' ends to keep them
/// as they were. The new total is written to the run's config.toml, so a
/// later resume keeps it. Fails on a total below the newest checkpoint's
/// step, which would end the run before where it stands.
pub fn extend(run_dir: &Path, total_steps: u64) -> anyhow::Result<()> {
    let path = run_dir.join("config.toml");
    let mut cfg = RunConfig::load(&path)
        .with_context(|| format!("{} is not a run directory", run_dir.display()))?;
    let ckpts = run_dir.join("checkpoints");
    if let Ok(latest) = std::fs::read_to_string(ckpts.join("latest")) {
        let trainer = ckpts.join(latest.trim()).join("trainer.json");
        let bytes = std::fs::read(&trainer)
            .with_context(|| format!("cannot read {}", trainer.display()))?;
        let json: serde_json::Value = serde_json::from_slice(&bytes)
            .with_context(|| format!("{} is not a trainer state", trainer.display()))?;
        let step = json["step"].as_u64().unwrap_or(0);
        if total_steps < step {
            bail!(
                "bad value for --steps: {total_steps} is below the step the run stands at ({step}); \
                 expected at least {step}"
            );
        }
    }
    cfg.train.total_steps = total_steps;
    cfg.validate()?;
    atomic_write(&path, cfg.to_toml().as_bytes())
}

fn new_agent(cfg: &RunConfig, env: &Env) -> anyhow::Result<Agent> {
    let [frames, height, width] = env.observation_space().shape;
    let shape = ObsShape {
        frames,
        height,
        width,
    };
    // The observation's sizes are the config's: name its keys.
    skyfollow_agent::qnet::check_network(shape, env.action_count()).map_err(|e| {
        anyhow::anyhow!("bad value for `task.observation` (stack, height, width): {e}")
    })?;
    let mut agent = Agent::new(
        cfg.agent.clone(),
        shape,
        env.action_count(),
        cfg.train.total_steps,
        cfg.seed,
    )?;
    agent.set_policy_metadata(
        crate::policies::ACTIONS_KEY,
        serde_json::to_string(&cfg.task.actions)?,
    );
    for key in crate::policies::PAINTED_KEYS {
        if cfg.task.observation.painted(key) == Some(true) {
            agent.set_policy_metadata(key, "true".into());
        }
    }
    if cfg.agent.mirror_probability > 0.0 {
        agent.set_action_mirror(mirror_twins(&cfg.task.actions)?)?;
    }
    Ok(agent)
}

/// Each action's mirror twin: the action with the same forward and vertical
/// speed and the opposite yaw rate (itself when it does not turn).
pub fn mirror_twins(actions: &[skyfollow_task::ActionSpec]) -> anyhow::Result<Vec<u32>> {
    actions
        .iter()
        .enumerate()
        .map(|(i, a)| {
            actions
                .iter()
                .position(|b| {
                    b.forward == a.forward
                        && b.vertical == a.vertical
                        && b.yaw_rate_deg == -a.yaw_rate_deg
                })
                .map(|j| j as u32)
                .ok_or_else(|| {
                    anyhow::anyhow!(
                        "bad value for `agent.mirror_probability`: above 0 it needs every action's mirror twin, \
                         and action {i} (forward {}, vertical {}, yaw rate {} deg/s) has none in `task.actions`; \
                         expected a table symmetric in yaw rate, or mirror_probability = 0",
                        a.forward,
                        a.vertical,
                        a.yaw_rate_deg
                    )
                })
        })
        .collect()
}

struct Logs {
    metrics: CsvLog,
    evals: CsvLog,
    events: EventWriter,
}

struct Trainer {
    run_dir: PathBuf,
    cfg: RunConfig,
    env: Env,
    agent: Agent,
    state: TrainerState,
    logs: Logs,
}

impl Trainer {
    /// The trainer over what [`start`] builds fresh or [`resume`] loads
    /// from a checkpoint.
    fn new(
        run_dir: &Path,
        cfg: RunConfig,
        env: Env,
        agent: Agent,
        state: TrainerState,
        logs: Logs,
    ) -> Self {
        Trainer {
            run_dir: run_dir.to_path_buf(),
            cfg,
            env,
            agent,
            state,
            logs,
        }
    }

    fn run(mut self, opts: TrainOptions, resumed: bool) -> anyhow::Result<TrainOutcome> {
        let total = self.cfg.train.total_steps;
        let stop_at = opts.stop_at.unwrap_or(total).min(total);
        let mut eval_env = build_eval_env(&self.cfg, &opts.backend)?;
        let mut bar = Progress::new(opts.progress, total, self.state.step);
        let mut recent: VecDeque<f64> =
            crate::metrics::read_metrics(&self.run_dir.join("metrics.csv"))
                .map(|rows| {
                    rows.iter()
                        .rev()
                        .take(20)
                        .map(|r| r.episode_return)
                        .collect()
                })
                .unwrap_or_default();

        let mut teacher = match self.cfg.train.teacher.as_str() {
            "" => None,
            name => Some(crate::policies::build_policy(name, &self.cfg, &self.env)?),
        };
        let mut guard = self.cfg.guard.enabled.then(|| {
            let commands = crate::policies::commands(&self.env);
            let airframe = crate::policies::airframe(&self.cfg, &self.env);
            Guard::new(
                Chosen::default(),
                self.cfg.guard.clone(),
                commands,
                airframe,
            )
        });

        // Stand at the start of the episode in flight (replaying its actions on resume).
        let seed = episode_seed(self.cfg.seed, self.state.episode);
        let (mut obs, mut info) = self.env.reset(seed)?;
        let episode_start = self.state.step - self.state.episode_actions.len() as u64;
        let (mut by_teacher, mut labelled) =
            self.teacher_roles(teacher.is_some(), seed, episode_start);
        if let Some(t) = teacher.as_mut() {
            t.reset(seed);
        }
        let budget = self.cfg.task.max_steps;
        let mut stats = EpisodeStats::new(seed, budget);
        if resumed {
            // Without a saved replay buffer (`save_replay = false`) the
            // buffer is empty: refill it with the episode in flight, so the
            // next step has a start to follow.
            let refill = self.agent.replay().is_empty();
            if refill {
                self.agent.observe_reset(obs.latest())?;
            }
            for &a in &self.state.episode_actions {
                // The teacher's state (the side it last saw the person) follows the replay.
                let label = match teacher.as_mut() {
                    Some(t) if labelled => Some(t.act(&obs, &info)),
                    _ => None,
                };
                let s = self.env.step(a as usize)?;
                if refill {
                    self.agent.observe_step(
                        a as usize,
                        s.reward,
                        s.obs.latest(),
                        s.terminated,
                        s.truncated,
                    )?;
                    if let (Some(l), Some(t)) = (label, teacher.as_ref()) {
                        observe_label(&mut self.agent, t, l)?;
                    }
                }
                stats.record(s.reward, &s.info, s.truncated);
                obs = s.obs;
                info = s.info;
            }
        } else {
            self.agent.observe_reset(obs.latest())?;
            self.agent.reset_diagnostics();
        }

        let started = Instant::now();
        let first_step = self.state.step;
        while self.state.step < stop_at {
            if opts.interrupt.is_some_and(|f| f.load(Ordering::Relaxed)) {
                bar.println("interrupted: writing a checkpoint");
                break;
            }
            // 1. act (the exploration strategy decides, or the teacher
            // flies this episode), 2. step the Env.
            let label = match teacher.as_mut() {
                Some(t) if labelled => Some(t.act(&obs, &info)),
                _ => None,
            };
            let action = match label {
                Some(a) if by_teacher => a,
                _ => {
                    let a = match guard.as_mut() {
                        Some(g) => {
                            let (a, _, q) = self.agent.act_with_q(&obs.data, self.state.step)?;
                            *g.inner_mut() = Chosen {
                                action: a,
                                costs: q.iter().map(|v| -v).collect(),
                            };
                            g.act(&obs, &info)
                        }
                        None => self.agent.act(&obs.data, self.state.step)?.0,
                    };
                    takeover(teacher.as_deref(), label, a, self.cfg.train.takeover_cost)
                }
            };
            let s = self.env.step(action)?;
            self.state.step += 1;
            let step = self.state.step;
            // 3. remember the transition (with the teacher's label), 4. learn from replay.
            self.agent
                .observe_step(action, s.reward, s.obs.latest(), s.terminated, s.truncated)?;
            if let (Some(l), Some(t)) = (label, teacher.as_ref()) {
                observe_label(&mut self.agent, t, l)?;
            }
            if let Some(u) = self.agent.train_step(step)? {
                self.state.loss_sum += u.loss as f64;
                self.state.loss_count += 1;
                self.state.updates += 1;
                if self
                    .state
                    .updates
                    .is_multiple_of(self.cfg.train.log_every_updates)
                {
                    let t = now_secs();
                    self.logs.events.scalar("train/loss", u.loss, step, t)?;
                    self.logs.events.scalar("train/mean_q", u.mean_q, step, t)?;
                    self.logs
                        .events
                        .scalar("train/grad_norm", u.grad_norm, step, t)?;
                }
            }
            stats.record(s.reward, &s.info, s.truncated);
            self.state.episode_actions.push(action as u32);
            // 5. at the episode's end: log it and start the next one.
            if s.terminated || s.truncated {
                let mut row = self.episode_row(&stats);
                row.teacher = by_teacher;
                self.log_episode(&row)?;
                recent.push_front(row.episode_return);
                recent.truncate(20);
                self.state.episode += 1;
                self.state.episode_actions.clear();
                self.state.loss_sum = 0.0;
                self.state.loss_count = 0;
                let seed = episode_seed(self.cfg.seed, self.state.episode);
                (obs, info) = self.env.reset(seed)?;
                (by_teacher, labelled) =
                    self.teacher_roles(teacher.is_some(), seed, self.state.step);
                if let Some(t) = teacher.as_mut() {
                    t.reset(seed);
                }
                stats = EpisodeStats::new(seed, budget);
                self.agent.observe_reset(obs.latest())?;
                self.agent.reset_diagnostics();
            } else {
                obs = s.obs;
                info = s.info;
            }
            if self.cfg.train.eval_every > 0 && step.is_multiple_of(self.cfg.train.eval_every) {
                let summary = self.evaluate(&mut eval_env)?;
                bar.println(format!(
                    "step {step}: eval follow rate {:.2}, return {:.2} ± {:.2}, collisions {:.2} (person {:.2})",
                    summary.follow_rate,
                    summary.mean_return,
                    summary.std_return,
                    summary.collision_rate,
                    summary.person_collision_rate
                ));
            }
            if step.is_multiple_of(self.cfg.train.checkpoint_every) {
                self.checkpoint()?;
            }
            if step.is_multiple_of(25) || step == stop_at {
                let m = (!recent.is_empty())
                    .then(|| recent.iter().take(10).sum::<f64>() / recent.len().min(10) as f64);
                bar.update(step, self.state.episode, m);
            }
        }
        bar.bar.finish_and_clear();
        if !self
            .state
            .step
            .is_multiple_of(self.cfg.train.checkpoint_every)
            || self.state.step == first_step
        {
            self.checkpoint()?;
        }
        let finished = self.state.step >= total;
        let mut final_eval = None;
        if finished {
            self.agent
                .save_weights(&self.run_dir.join("final.safetensors"))?;
            let summary = self.evaluate(&mut eval_env)?;
            let elapsed = started.elapsed().as_secs_f64();
            let doc = serde_json::json!({
                "steps": self.state.step,
                "episodes": self.state.episode,
                "steps_per_sec_this_session": (self.state.step - first_step) as f64 / elapsed.max(1e-9),
                "final_eval": summary,
                "best_eval_return": self.state.best_eval_return,
                "best_eval_follow_rate": self.state.best_eval_follow_rate,
            });
            atomic_write(
                &self.run_dir.join("summary.json"),
                serde_json::to_string_pretty(&doc)?.as_bytes(),
            )?;
            final_eval = Some(summary);
        }
        Ok(TrainOutcome {
            run_dir: self.run_dir,
            steps: self.state.step,
            episodes: self.state.episode,
            finished,
            final_eval,
        })
    }

    /// Whether `train.teacher` flies the episode of `seed` that starts at
    /// global step `start`: inside the teacher's window, with
    /// `teacher_probability`, drawn from the seed alone.
    fn teacher_flies(&self, seed: u64, start: u64) -> bool {
        let t = &self.cfg.train;
        // A second SplitMix64 draw of the seed: independent of the world's own use of it.
        let u = (episode_seed(seed ^ 0x7eac_4e25, 1) >> 11) as f64 / (1u64 << 53) as f64;
        self.in_teacher_window(start) && u < t.teacher_probability
    }

    fn in_teacher_window(&self, start: u64) -> bool {
        let t = &self.cfg.train;
        start < (t.teacher_fraction * t.total_steps as f64) as u64
    }

    /// For the episode of `seed` starting at step `start` (with a teacher
    /// configured): whether the teacher flies it, and whether its steps
    /// carry the teacher's labels (`train.teacher_labels`).
    fn teacher_roles(&self, has_teacher: bool, seed: u64, start: u64) -> (bool, bool) {
        let flies = has_teacher && self.teacher_flies(seed, start);
        let every = self.cfg.train.teacher_labels == "every-step";
        (
            flies,
            flies || (has_teacher && every && self.in_teacher_window(start)),
        )
    }

    fn episode_row(&self, stats: &EpisodeStats) -> EpisodeRow {
        let diag = self.agent.diagnostics();
        let get = |k: &str| {
            diag.iter()
                .find(|(n, _)| *n == k)
                .map_or(f64::NAN, |&(_, v)| v)
        };
        EpisodeRow {
            step: self.state.step,
            episode: self.state.episode,
            seed: stats.seed,
            episode_return: stats.episode_return,
            length: stats.length,
            collided: stats.collided as u8,
            end: stats.end.as_str().to_string(),
            follow_rate: stats.follow_rate(),
            tracking_rate: stats.tracking_rate(),
            mean_centring_error: stats.mean_centring_error(),
            mean_follow_distance: stats.mean_follow_distance(),
            epsilon: get("epsilon"),
            explore_fraction: get("explore_fraction"),
            convergence_error: get("mean_convergence_error"),
            loss: if self.state.loss_count == 0 {
                f64::NAN
            } else {
                self.state.loss_sum / self.state.loss_count as f64
            },
            teacher: false,
        }
    }

    fn log_episode(&mut self, row: &EpisodeRow) -> anyhow::Result<()> {
        self.logs.metrics.write(row)?;
        let t = now_secs();
        let ev = &mut self.logs.events;
        ev.scalar("episode/return", row.episode_return as f32, row.step, t)?;
        ev.scalar("episode/length", row.length as f32, row.step, t)?;
        ev.scalar("episode/collided", row.collided as f32, row.step, t)?;
        ev.scalar("episode/follow_rate", row.follow_rate as f32, row.step, t)?;
        ev.scalar(
            "episode/tracking_rate",
            row.tracking_rate as f32,
            row.step,
            t,
        )?;
        for (name, v) in self.agent.diagnostics() {
            ev.scalar(&format!("explore/{name}"), v as f32, row.step, t)?;
        }
        Ok(())
    }

    /// Greedy evaluation on the evaluation seeds; keeps the best policy by
    /// follow rate (the headline measure; return breaks ties). Return alone
    /// would favour a follower that loses the person and cruises for the
    /// search reward.
    ///
    /// With `agent.average_tau` the policy is the averaged network; the
    /// online one is scored on the same episodes first, as `d3qn-online`
    /// in evals.csv, so that every such run measures what the average gives.
    fn evaluate(&mut self, eval_env: &mut Env) -> anyhow::Result<EvalSummary> {
        let t = &self.cfg.train;
        let mut score = |net: Box<dyn Policy + '_>, name: &str| -> anyhow::Result<EvalSummary> {
            let mut policy = crate::policies::guarded(net, &self.cfg, eval_env);
            let mut summary = skyfollow_task::evaluate(
                eval_env,
                &mut policy,
                t.eval_episodes,
                t.eval_seed,
                |_| {},
            )?;
            summary.policy = name.into();
            Ok(summary)
        };
        let summary = match self.agent.averaged_policy()? {
            Some(avg) => {
                let online = score(Box::new(Greedy::new("d3qn", &self.agent)), "d3qn-online")?;
                self.logs.evals.write(&online)?;
                score(Box::new(Greedy::new("d3qn", avg)), "d3qn")?
            }
            None => score(Box::new(Greedy::new("d3qn", &self.agent)), "d3qn")?,
        };
        self.logs.evals.write(&summary)?;
        let (step, now) = (self.state.step, now_secs());
        let scalars = skyfollow_sim::keyed!(summary: follow_rate, mean_return, tracking_rate,
            collision_rate, person_collision_rate);
        for (name, v) in scalars {
            let tag = format!("eval/{name}");
            self.logs.events.scalar(&tag, v as f32, step, now)?;
        }
        let better = match (
            self.state.best_eval_follow_rate,
            self.state.best_eval_return,
        ) {
            (Some(f), Some(r)) => (summary.follow_rate, summary.mean_return) > (f, r),
            _ => true,
        };
        if better {
            self.state.best_eval_return = Some(summary.mean_return);
            self.state.best_eval_follow_rate = Some(summary.follow_rate);
            self.agent
                .save_weights(&self.run_dir.join("best.safetensors"))?;
        }
        Ok(summary)
    }

    /// Writes `checkpoints/step-N/` completely, then points `latest` at it.
    fn checkpoint(&mut self) -> anyhow::Result<()> {
        self.state.metrics_len = self.logs.metrics.flush()?;
        self.state.evals_len = self.logs.evals.flush()?;
        self.state.events_len = self.logs.events.flush()?;
        let ckpts = self.run_dir.join("checkpoints");
        let name = format!("step-{:010}", self.state.step);
        let tmp = ckpts.join(format!("{name}.tmp"));
        let _ = std::fs::remove_dir_all(&tmp);
        std::fs::create_dir_all(&tmp)?;
        self.agent.save_checkpoint(&tmp)?;
        atomic_write(
            &tmp.join("trainer.json"),
            &serde_json::to_vec_pretty(&self.state)?,
        )?;
        let dst = ckpts.join(&name);
        let _ = std::fs::remove_dir_all(&dst);
        std::fs::rename(&tmp, &dst)?;
        atomic_write(&ckpts.join("latest"), name.as_bytes())?;
        // Keep the newest `keep_checkpoints` complete checkpoints.
        let mut all: Vec<String> = std::fs::read_dir(&ckpts)?
            .filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
            .filter(|n| n.starts_with("step-") && !n.ends_with(".tmp"))
            .collect();
        all.sort();
        let excess = all.len().saturating_sub(self.cfg.train.keep_checkpoints);
        for old in &all[..excess] {
            let _ = std::fs::remove_dir_all(ckpts.join(old));
        }
        Ok(())
    }
}

/// The agent's own choice of a training step (exploration included) and
/// its negated Q-values, for the [`Guard`] to check (`guard.enabled`: the
/// student flies its DAgger episodes behind the guard it is flown with).
#[derive(Default)]
struct Chosen {
    action: usize,
    costs: Vec<f32>,
}

impl Policy for Chosen {
    fn name(&self) -> String {
        "d3qn".into()
    }
    fn act(&mut self, _obs: &Observation, _info: &StepInfo) -> usize {
        self.action
    }
    fn action_costs(&self) -> Option<&[f32]> {
        Some(&self.costs)
    }
}

/// The run's progress on stderr: a bar on a terminal; in a log file (stderr
/// not a terminal, where indicatif draws nothing) a line a minute and the
/// evaluations' lines, so a background run shows where it is.
struct Progress {
    bar: ProgressBar,
    /// Lines go to a log instead of the bar.
    plain: bool,
    total: u64,
    started: Instant,
    start_step: u64,
    last_line: Instant,
}

impl Progress {
    fn new(show: bool, total: u64, pos: u64) -> Self {
        let bar = if show {
            let bar = ProgressBar::new(total);
            bar.set_style(
                ProgressStyle::with_template(
                    "{bar:30} {pos}/{len} steps | {per_sec} | ETA {eta} | {msg}",
                )
                .expect("valid template"),
            );
            bar.set_position(pos);
            bar
        } else {
            ProgressBar::hidden()
        };
        Self {
            plain: show && bar.is_hidden(),
            bar,
            total,
            started: Instant::now(),
            start_step: pos,
            last_line: Instant::now(),
        }
    }

    /// A line above the bar (or in the log).
    fn println(&self, line: impl AsRef<str>) {
        if self.plain {
            eprintln!("{}", line.as_ref());
        } else {
            self.bar.println(line);
        }
    }

    /// The bar's position and message; in a log, a line each minute.
    fn update(&mut self, step: u64, episode: u64, mean_return: Option<f64>) {
        let ret = mean_return.map_or(String::new(), |m| format!(" | return(10) {m:.2}"));
        if !self.plain {
            self.bar.set_position(step);
            self.bar.set_message(format!("ep {episode}{ret}"));
            return;
        }
        if self.last_line.elapsed().as_secs() < 60 && step < self.total {
            return;
        }
        self.last_line = Instant::now();
        let rate = (step - self.start_step) as f64 / self.started.elapsed().as_secs_f64().max(1e-9);
        let eta = (self.total.saturating_sub(step)) as f64 / rate.max(1e-9);
        eprintln!(
            "step {step}/{} | {rate:.0} steps/s | ETA {:.0} min | ep {episode}{ret}",
            self.total,
            eta / 60.0
        );
    }
}

/// The action flown on an agent's step: the teacher's `label` where it
/// scores the agent's `action` more than `threshold` above its own best
/// (`train.takeover_cost`; 0 is off), else the agent's.
fn takeover(
    teacher: Option<&dyn Policy>,
    label: Option<usize>,
    action: usize,
    threshold: f64,
) -> usize {
    let (Some(t), Some(l)) = (teacher, label) else {
        return action;
    };
    match t.action_costs() {
        Some(c) if threshold > 0.0 && ((c[action] - c[l]) as f64) > threshold => l,
        _ => action,
    }
}

/// Records the teacher's label of the step just observed: its costs of every
/// action when it scores them (the planner's dense labels), else its action.
fn observe_label(agent: &mut Agent, teacher: &dyn Policy, label: usize) -> anyhow::Result<()> {
    match teacher.action_costs() {
        Some(costs) => agent.observe_label_costs(costs)?,
        None => agent.observe_label(label)?,
    }
    Ok(())
}

fn now_secs() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

/// Writes `bytes` to a temporary file beside `path`, synced to disk, then
/// renames it over `path`: readers see the old file or the new one, never
/// half of one, even after a power cut (the agent's checkpoint writer).
pub fn atomic_write(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    use std::io::Write;
    skyfollow_agent::io::write_atomic(path, |w| Ok(w.write_all(bytes)?))
        .with_context(|| format!("cannot write {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A teacher that scores the actions with fixed costs.
    struct Scored(Vec<f32>);
    impl Policy for Scored {
        fn name(&self) -> String {
            "scored".into()
        }
        fn act(&mut self, _: &Observation, _: &StepInfo) -> usize {
            0
        }
        fn action_costs(&self) -> Option<&[f32]> {
            Some(&self.0)
        }
    }

    #[test]
    fn the_teacher_takes_over_only_past_the_threshold() {
        let t = Scored(vec![0.0, 0.5, 1000.0]);
        let t = Some(&t as &dyn Policy);
        // A small gap stays the agent's; a collision is the teacher's.
        assert_eq!(takeover(t, Some(0), 1, 10.0), 1);
        assert_eq!(takeover(t, Some(0), 2, 10.0), 0);
        // Off, or without a label or a scoring teacher: the agent's.
        assert_eq!(takeover(t, Some(0), 2, 0.0), 2);
        assert_eq!(takeover(t, None, 2, 10.0), 2);
        assert_eq!(takeover(None, Some(0), 2, 10.0), 2);
    }

    /// `trainer.json` of a run 5 steps into its first episode, with the
    /// given `events_file`, log lengths and actions.
    fn state_json(events_file: &str, metrics_len: u64, actions: &[u32]) -> Vec<u8> {
        serde_json::to_vec(&TrainerState {
            step: 5,
            episode_actions: actions.to_vec(),
            metrics_len,
            evals_len: 10,
            events_file: events_file.into(),
            events_len: 10,
            ..TrainerState::default()
        })
        .unwrap()
    }

    fn check(json: &[u8]) -> anyhow::Result<TrainerState> {
        let lens = |name: &str| -> Option<u64> {
            ["metrics.csv", "evals.csv", "events.out.tfevents.1"]
                .contains(&name)
                .then_some(100)
        };
        TrainerState::from_json(json, Path::new("ckpt/trainer.json"), 3, 20, lens)
    }

    #[test]
    fn a_trainer_state_that_fits_its_run_is_accepted() {
        let st = check(&state_json("events.out.tfevents.1", 50, &[0, 2, 1])).unwrap();
        assert_eq!(st.episode_actions, [0, 2, 1]);
    }

    #[test]
    fn a_trainer_state_pointing_outside_the_run_or_past_its_logs_is_refused() {
        // Resume truncates the events file: it must be one of the run's.
        for name in ["../../etc/passwd", "/tmp/x", "..", ""] {
            let e = format!("{:#}", check(&state_json(name, 50, &[])).unwrap_err());
            assert!(
                e.contains("events_file") && e.contains("ckpt/trainer.json"),
                "{e}"
            );
        }
        // Cutting a log "back" to past its end would pad it with zeros.
        let e = format!(
            "{:#}",
            check(&state_json("events.out.tfevents.1", 1 << 40, &[])).unwrap_err()
        );
        assert!(e.contains("metrics.csv was 1099511627776 bytes"), "{e}");
        // A missing events file.
        let e = format!(
            "{:#}",
            check(&state_json("events.out.tfevents.2", 50, &[])).unwrap_err()
        );
        assert!(e.contains("has no events.out.tfevents.2"), "{e}");
        // The episode in flight is replayed: its actions must exist and fit.
        let e = format!(
            "{:#}",
            check(&state_json("events.out.tfevents.1", 50, &[0, 7])).unwrap_err()
        );
        assert!(e.contains("action 7") && e.contains("below 3"), "{e}");
        let e = format!(
            "{:#}",
            check(&state_json("events.out.tfevents.1", 50, &[0; 21])).unwrap_err()
        );
        assert!(
            e.contains("21 actions") && e.contains("task.max_steps = 20"),
            "{e}"
        );
    }
}
