//! Exploration strategies behind one trait, selected by name.
//!
//! - `epsilon`: epsilon-greedy with linear decay.
//! - `adaptive-epsilon`: value-difference based exploration (Tokic 2010),
//!   epsilon driven by the TD errors of the training batches.
//! - `convergence`: convergence-based exploration (Masadeh et al. 2018, as
//!   adapted by the article): before `T'`, random actions that have not
//!   converged yet; after `T'`, greedy.

use crate::{AgentError, ExplorationConfig};
use rand::seq::SliceRandom;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The strategy names accepted in `agent.exploration.strategy`.
pub const STRATEGIES: [&str; 3] = ["epsilon", "adaptive-epsilon", "convergence"];

/// Index of the largest value (the first one on ties).
pub fn argmax(q: &[f32]) -> usize {
    let mut best = 0;
    for (i, v) in q.iter().enumerate() {
        if *v > q[best] {
            best = i;
        }
    }
    best
}

/// Index of the smallest value (the first on ties), as [`argmax`] of the negation.
pub fn argmin(v: &[f32]) -> usize {
    let mut best = 0;
    for (i, x) in v.iter().enumerate() {
        if *x < v[best] {
            best = i;
        }
    }
    best
}

/// Lazily computed values of the current state: a strategy asks only for
/// what it needs (a random epsilon action needs no forward pass).
pub trait QSource {
    /// Online Q-values of the current state.
    fn q_values(&mut self) -> Result<Vec<f32>, AgentError>;
    /// `|Q_online(s, a) - Q_target(s, a)|` per action of the current state.
    fn convergence_errors(&mut self) -> Result<Vec<f32>, AgentError>;
}

/// Fixed values, for tests and callers that already have them.
pub struct FixedQ {
    pub q: Vec<f32>,
    pub errors: Vec<f32>,
}

impl QSource for FixedQ {
    fn q_values(&mut self) -> Result<Vec<f32>, AgentError> {
        Ok(self.q.clone())
    }
    fn convergence_errors(&mut self) -> Result<Vec<f32>, AgentError> {
        Ok(self.errors.clone())
    }
}

/// An action and whether it was exploratory (not the greedy choice rule).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Choice {
    pub action: usize,
    pub explored: bool,
}

/// One exploration strategy. Its state (all it carries between calls) is
/// serialisable so a resumed run continues exactly.
pub trait Exploration: Send {
    /// The name it is selected by.
    fn name(&self) -> &'static str;
    /// Chooses the action at global `step` among `n_actions`.
    fn choose(
        &mut self,
        step: u64,
        n_actions: usize,
        q: &mut dyn QSource,
        rng: &mut ChaCha8Rng,
    ) -> Result<Choice, AgentError>;
    /// Feeds the TD errors of a training batch (only VDBE uses them).
    fn observe_td_errors(&mut self, _td: &[f32]) {}
    /// Named diagnostics over the actions since the last [`Self::reset_window`].
    fn diagnostics(&self) -> Vec<(&'static str, f64)>;
    /// Starts a new diagnostics window (e.g. per episode).
    fn reset_window(&mut self);
    /// Serialised state for a checkpoint.
    fn state(&self) -> serde_json::Value;
    /// Restores the state written by [`Self::state`].
    fn load_state(&mut self, state: &serde_json::Value) -> Result<(), AgentError>;
}

/// Builds the configured strategy for a run of `total_steps` steps.
pub fn from_config(
    cfg: &ExplorationConfig,
    total_steps: u64,
) -> Result<Box<dyn Exploration>, AgentError> {
    cfg.validate()?;
    Ok(match cfg.strategy.as_str() {
        "epsilon" => Box::new(LinearEpsilon {
            start: cfg.epsilon_start,
            end: cfg.epsilon_end,
            decay_steps: (cfg.epsilon_fraction * total_steps as f64) as u64,
            s: EpsState::default(),
        }),
        "adaptive-epsilon" => Box::new(Vdbe {
            delta: cfg.vdbe_delta,
            sigma: cfg.vdbe_sigma,
            s: VdbeState {
                epsilon: cfg.epsilon_start,
                window: Window::default(),
            },
        }),
        "convergence" => Box::new(Convergence {
            until: (cfg.convergence_fraction * total_steps as f64) as u64,
            delta_c: cfg.convergence_delta,
            fixed_scale: cfg.convergence_scale,
            momentum: cfg.convergence_scale_momentum,
            s: ConvState::default(),
        }),
        other => {
            return Err(AgentError::Config(format!(
                "bad value for `agent.exploration.strategy`: {other:?}: expected one of {}",
                STRATEGIES.join(", ")
            )))
        }
    })
}

/// Counts over a diagnostics window.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct Window {
    actions: u64,
    explored: u64,
    conv_error_sum: f64,
    conv_error_n: u64,
}

impl Window {
    fn record(&mut self, c: Choice) -> Choice {
        self.actions += 1;
        self.explored += c.explored as u64;
        c
    }
    fn explore_fraction(&self) -> f64 {
        if self.actions == 0 {
            0.0
        } else {
            self.explored as f64 / self.actions as f64
        }
    }
}

/// The trait methods every strategy shares: its state lives in `self.s`
/// (serialisable, with a `window` of counts).
macro_rules! window_and_state_methods {
    () => {
        fn reset_window(&mut self) {
            self.s.window = Window::default();
        }
        fn state(&self) -> serde_json::Value {
            serde_json::to_value(&self.s).expect("plain data serialises")
        }
        fn load_state(&mut self, v: &serde_json::Value) -> Result<(), AgentError> {
            self.s = load(self.name(), v)?;
            Ok(())
        }
    };
}

fn load<T: for<'de> Deserialize<'de>>(name: &str, v: &serde_json::Value) -> Result<T, AgentError> {
    serde_json::from_value(v.clone())
        .map_err(|e| AgentError::Format(format!("{name} exploration state: {e}")))
}

fn epsilon_greedy(
    eps: f64,
    n: usize,
    q: &mut dyn QSource,
    rng: &mut ChaCha8Rng,
) -> Result<Choice, AgentError> {
    if rng.gen::<f64>() < eps {
        Ok(Choice {
            action: rng.gen_range(0..n),
            explored: true,
        })
    } else {
        Ok(Choice {
            action: argmax(&q.q_values()?),
            explored: false,
        })
    }
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct EpsState {
    epsilon: f64,
    window: Window,
}

/// Epsilon-greedy with epsilon decaying linearly from `start` to `end` over `decay_steps`.
pub struct LinearEpsilon {
    start: f64,
    end: f64,
    decay_steps: u64,
    s: EpsState,
}

impl LinearEpsilon {
    /// Epsilon at `step`.
    pub fn epsilon_at(&self, step: u64) -> f64 {
        if self.decay_steps == 0 || step >= self.decay_steps {
            return self.end;
        }
        self.start + (self.end - self.start) * step as f64 / self.decay_steps as f64
    }
}

impl Exploration for LinearEpsilon {
    fn name(&self) -> &'static str {
        "epsilon"
    }
    fn choose(
        &mut self,
        step: u64,
        n: usize,
        q: &mut dyn QSource,
        rng: &mut ChaCha8Rng,
    ) -> Result<Choice, AgentError> {
        self.s.epsilon = self.epsilon_at(step);
        let c = epsilon_greedy(self.s.epsilon, n, q, rng)?;
        Ok(self.s.window.record(c))
    }
    fn diagnostics(&self) -> Vec<(&'static str, f64)> {
        vec![
            ("epsilon", self.s.epsilon),
            ("explore_fraction", self.s.window.explore_fraction()),
        ]
    }
    window_and_state_methods!();
}

#[derive(Clone, Debug, Serialize, Deserialize)]
struct VdbeState {
    epsilon: f64,
    window: Window,
}

/// VDBE (Tokic 2010): `eps <- delta * f + (1 - delta) * eps` after each
/// training batch, with `f` the batch mean of
/// `(1 - e^(-|TD|/sigma)) / (1 + e^(-|TD|/sigma))`: large TD errors (the
/// value estimates still move) raise epsilon, small ones lower it.
pub struct Vdbe {
    delta: f64,
    sigma: f64,
    s: VdbeState,
}

impl Vdbe {
    /// `f(|TD|)` of Tokic's VDBE.
    pub fn f(td: f64, sigma: f64) -> f64 {
        let e = (-td.abs() / sigma).exp();
        (1.0 - e) / (1.0 + e)
    }
    /// The current epsilon.
    pub fn epsilon(&self) -> f64 {
        self.s.epsilon
    }
}

impl Exploration for Vdbe {
    fn name(&self) -> &'static str {
        "adaptive-epsilon"
    }
    fn choose(
        &mut self,
        _step: u64,
        n: usize,
        q: &mut dyn QSource,
        rng: &mut ChaCha8Rng,
    ) -> Result<Choice, AgentError> {
        let c = epsilon_greedy(self.s.epsilon, n, q, rng)?;
        Ok(self.s.window.record(c))
    }
    fn observe_td_errors(&mut self, td: &[f32]) {
        if td.is_empty() {
            return;
        }
        let f = td
            .iter()
            .map(|t| Self::f(*t as f64, self.sigma))
            .sum::<f64>()
            / td.len() as f64;
        self.s.epsilon = self.delta * f + (1.0 - self.delta) * self.s.epsilon;
    }
    fn diagnostics(&self) -> Vec<(&'static str, f64)> {
        vec![
            ("epsilon", self.s.epsilon),
            ("explore_fraction", self.s.window.explore_fraction()),
        ]
    }
    window_and_state_methods!();
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct ConvState {
    /// Running scale of the convergence error (None until the first observation).
    scale: Option<f64>,
    window: Window,
}

/// Convergence-based exploration. Before step `T'` (`until`): try actions in
/// a random order and take the first whose normalised convergence error
/// `err / scale` is at least `delta_c` (not converged); if every action has
/// converged, take the greedy one. From `T'` on: greedy. While the running
/// scale is still zero (the networks have not diverged at all, e.g. before
/// the first update), nothing counts as converged: nothing has been learned.
pub struct Convergence {
    until: u64,
    delta_c: f64,
    fixed_scale: Option<f64>,
    momentum: f64,
    s: ConvState,
}

impl Convergence {
    /// The scale errors are divided by.
    pub fn scale(&self) -> Option<f64> {
        self.fixed_scale.or(self.s.scale)
    }
}

impl Exploration for Convergence {
    fn name(&self) -> &'static str {
        "convergence"
    }
    fn choose(
        &mut self,
        step: u64,
        n: usize,
        q: &mut dyn QSource,
        rng: &mut ChaCha8Rng,
    ) -> Result<Choice, AgentError> {
        if step >= self.until {
            let a = argmax(&q.q_values()?);
            return Ok(self.s.window.record(Choice {
                action: a,
                explored: false,
            }));
        }
        let errs = q.convergence_errors()?;
        if errs.len() != n {
            return Err(AgentError::Shape(format!(
                "{} convergence errors, expected {n}",
                errs.len()
            )));
        }
        let mean = errs.iter().map(|e| *e as f64).sum::<f64>() / n as f64;
        self.s.window.conv_error_sum += mean;
        self.s.window.conv_error_n += 1;
        if self.fixed_scale.is_none() {
            self.s.scale = Some(match self.s.scale {
                None => mean,
                Some(s) => self.momentum * s + (1.0 - self.momentum) * mean,
            });
        }
        let scale = self.scale().unwrap_or(0.0);
        let mut order: Vec<usize> = (0..n).collect();
        order.shuffle(rng);
        let unconverged = order
            .into_iter()
            .find(|a| scale <= 1e-12 || errs[*a] as f64 / scale >= self.delta_c);
        let c = match unconverged {
            Some(a) => Choice {
                action: a,
                explored: true,
            },
            None => Choice {
                action: argmax(&q.q_values()?),
                explored: false,
            },
        };
        Ok(self.s.window.record(c))
    }
    fn diagnostics(&self) -> Vec<(&'static str, f64)> {
        let w = &self.s.window;
        let mean = if w.conv_error_n == 0 {
            0.0
        } else {
            w.conv_error_sum / w.conv_error_n as f64
        };
        vec![
            ("epsilon", w.explore_fraction()),
            ("explore_fraction", w.explore_fraction()),
            ("mean_convergence_error", mean),
            ("convergence_scale", self.scale().unwrap_or(0.0)),
        ]
    }
    window_and_state_methods!();
}
