use super::{err_text, shape, SMALL};
use crate::qnet::ObsShape;
use crate::{Agent, AgentConfig, ExplorationConfig, Policy, TargetUpdate};

/// A deterministic toy environment whose frames depend on the actions taken,
/// so any divergence in the agent shows up in what it sees next.
struct ToyEnv {
    shape: ObsShape,
    stack: Vec<u8>,
    t: u64,
    ep_t: u64,
}

impl ToyEnv {
    fn new(shape: ObsShape) -> Self {
        Self {
            shape,
            stack: vec![0; shape.len()],
            t: 0,
            ep_t: 0,
        }
    }
    fn frame(&self, action: usize) -> Vec<u8> {
        (0..self.shape.frame_len())
            .map(|i| ((i as u64 * 7 + self.t * 13 + action as u64 * 31) % 251) as u8)
            .collect()
    }
    fn reset(&mut self) -> Vec<u8> {
        self.ep_t = 0;
        let f = self.frame(0);
        for k in 0..self.shape.frames {
            self.stack[k * f.len()..(k + 1) * f.len()].copy_from_slice(&f);
        }
        f
    }
    /// (reward, frame_after, terminated, truncated)
    fn step(&mut self, action: usize) -> (f32, Vec<u8>, bool, bool) {
        self.t += 1;
        self.ep_t += 1;
        let f = self.frame(action);
        let n = f.len();
        self.stack.copy_within(n.., 0);
        let len = self.stack.len();
        self.stack[len - n..].copy_from_slice(&f);
        let reward = if action.is_multiple_of(2) { 0.5 } else { -0.25 };
        (
            reward,
            f,
            self.ep_t == 7 && self.t.is_multiple_of(2),
            self.ep_t == 9,
        )
    }
}

fn cfg(strategy: &str) -> AgentConfig {
    AgentConfig {
        batch_size: 4,
        buffer_size: 64,
        learning_starts: 5,
        train_frequency: 2,
        target_update: TargetUpdate::Hard { every: 6 },
        save_replay: true,
        exploration: ExplorationConfig {
            strategy: strategy.into(),
            ..ExplorationConfig::default()
        },
        ..AgentConfig::default()
    }
}

/// Runs steps `from..to`, returning the actions taken.
fn run(
    agent: &mut Agent,
    env: &mut ToyEnv,
    from: u64,
    to: u64,
    need_reset: &mut bool,
) -> Vec<usize> {
    let mut actions = vec![];
    for step in from..to {
        if *need_reset {
            let f = env.reset();
            agent.observe_reset(&f).unwrap();
            agent.reset_diagnostics();
            *need_reset = false;
        }
        let (a, _) = agent.act(&env.stack.clone(), step).unwrap();
        let (r, f, term, trunc) = env.step(a);
        agent.observe_step(a, r, &f, term, trunc).unwrap();
        agent.train_step(step).unwrap();
        *need_reset = term || trunc;
        actions.push(a);
    }
    actions
}

fn weights(agent: &Agent) -> Vec<Vec<f32>> {
    let l = agent.learner();
    let mut w = l.params(crate::Net::Online).unwrap();
    w.extend(l.params(crate::Net::Target).unwrap());
    w
}

#[test]
fn resume_is_exact_for_every_strategy() {
    const N: u64 = 24;
    for strategy in ["epsilon", "adaptive-epsilon", "convergence"] {
        let mut whole = Agent::new(cfg(strategy), SMALL, 4, N, 42).unwrap();
        let mut env = ToyEnv::new(SMALL);
        let mut reset = true;
        let acts_whole = run(&mut whole, &mut env, 0, N, &mut reset);

        let mut first = Agent::new(cfg(strategy), SMALL, 4, N, 42).unwrap();
        let mut env = ToyEnv::new(SMALL);
        let mut reset = true;
        let mut acts = run(&mut first, &mut env, 0, N / 2, &mut reset);
        let dir = tempfile::tempdir().unwrap();
        first.save_checkpoint(dir.path()).unwrap();
        drop(first);
        let mut second = Agent::new(cfg(strategy), SMALL, 4, N, 42).unwrap();
        second.load_checkpoint(dir.path()).unwrap();
        acts.extend(run(&mut second, &mut env, N / 2, N, &mut reset));

        assert!(whole.updates() > 3, "{strategy}: updates happened");
        assert_eq!(acts, acts_whole, "{strategy}: same actions");
        assert_eq!(
            weights(&second),
            weights(&whole),
            "{strategy}: identical weights"
        );
        assert_eq!(
            second.diagnostics(),
            whole.diagnostics(),
            "{strategy}: same diagnostics"
        );
    }
}

#[test]
fn different_seeds_differ_and_same_seed_repeats() {
    let a = Agent::new(cfg("epsilon"), SMALL, 4, 10, 1).unwrap();
    let b = Agent::new(cfg("epsilon"), SMALL, 4, 10, 1).unwrap();
    let c = Agent::new(cfg("epsilon"), SMALL, 4, 10, 2).unwrap();
    assert_eq!(weights(&a), weights(&b));
    assert_ne!(weights(&a), weights(&c));
}

#[test]
fn policy_file_round_trips_and_checks_its_shape() {
    let mut agent = Agent::new(cfg("epsilon"), SMALL, 4, 20, 3).unwrap();
    let mut env = ToyEnv::new(SMALL);
    run(&mut agent, &mut env, 0, 12, &mut true);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("best.safetensors");
    agent.save_weights(&path).unwrap();
    let policy = Policy::load(&path, SMALL, 4).unwrap();
    let obs = env.stack.clone();
    assert_eq!(
        policy.q_values(&obs).unwrap(),
        agent.q_values(&obs).unwrap()
    );
    assert_eq!(policy.act(&obs).unwrap(), agent.act_greedy(&obs).unwrap());
    let other = shape(4, 84, 84);
    let err = err_text(Policy::load(&path, other, 4));
    assert!(
        err.contains("2x36x36 with 4 actions") && err.contains("4x84x84 with 4 actions"),
        "{err}"
    );
    let err = err_text(Policy::load(&path, SMALL, 8));
    assert!(err.contains("8 actions"), "{err}");
    // The header alone says what the file fits; other safetensors files are named as such.
    assert_eq!(Policy::file_shape(&path).unwrap(), (SMALL, 4));
    let other_file = path.with_file_name("not-a-policy.safetensors");
    let one = vec![("x".to_string(), vec![1], vec![0.5f32])];
    let meta = [("format".to_string(), "other".to_string())].into();
    crate::io::save_f32_tensors(&other_file, &one, meta).unwrap();
    let err = err_text(Policy::file_shape(&other_file));
    assert!(err.contains("not a skyfollow D3QN policy"), "{err}");
    std::fs::write(&other_file, b"junk").unwrap();
    let err = err_text(Policy::file_shape(&other_file));
    assert!(err.contains("not a safetensors file"), "{err}");
}

#[test]
fn a_policy_file_claiming_a_network_too_large_to_build_is_refused_from_its_header() {
    // The metadata sizes the task (`eval` fits the observation to it):
    // 42 x 4294967296 would need a network of 10^14 parameters.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("huge.safetensors");
    let one = vec![("x".to_string(), vec![1], vec![0.5f32])];
    let meta = [
        ("format", "skyfollow-d3qn-policy"),
        ("frames", "1"),
        ("height", "4294967296"),
        ("width", "42"),
        ("n_actions", "3"),
    ]
    .map(|(k, v)| (k.to_string(), v.to_string()))
    .into();
    crate::io::save_f32_tensors(&path, &one, meta).unwrap();
    let err = err_text(Policy::file_shape(&path));
    assert!(
        err.contains("huge.safetensors")
            && err.contains("1x4294967296x42")
            && err.contains("268435456 parameters"),
        "{err}"
    );
    let shape = shape(1, 4294967296, 42);
    assert!(Policy::load(&path, shape, 3).is_err());
}

#[test]
fn checkpoint_of_another_shape_is_refused_and_bad_input_is_named() {
    let agent = Agent::new(cfg("epsilon"), SMALL, 4, 20, 3).unwrap();
    let dir = tempfile::tempdir().unwrap();
    agent.save_checkpoint(dir.path()).unwrap();
    let mut other = Agent::new(cfg("epsilon"), SMALL, 5, 20, 3).unwrap();
    let err = err_text(other.load_checkpoint(dir.path()));
    assert!(err.contains("4 actions") && err.contains("5"), "{err}");
    let mut conv = Agent::new(cfg("convergence"), SMALL, 4, 20, 3).unwrap();
    assert!(
        conv.load_checkpoint(dir.path()).is_err(),
        "strategy mismatch refused"
    );
    let err = err_text(agent.act_greedy(&[0u8; 5]));
    assert!(err.contains("5 bytes, expected 2592"), "{err}");
    let too_small = shape(4, 20, 84);
    let err = err_text(Agent::new(cfg("epsilon"), too_small, 4, 20, 3));
    assert!(
        err.contains("4x20x84") && err.contains("at least 36"),
        "{err}"
    );
    let bad = AgentConfig {
        gamma: 1.5,
        ..cfg("epsilon")
    };
    let err = err_text(Agent::new(bad, SMALL, 4, 20, 3));
    assert!(err.contains("bad value for `agent.gamma`: 1.5"), "{err}");
}

#[test]
fn config_parses_from_toml_with_defaults_and_rejects_unknown_keys() {
    let c: AgentConfig = toml::from_str(
        "gamma = 0.9\ntarget_update = { kind = \"soft\", tau = 0.001 }\n[exploration]\nstrategy = \"convergence\"\n",
    )
    .unwrap();
    assert_eq!(c.gamma, 0.9);
    assert_eq!(c.target_update, TargetUpdate::Soft { tau: 0.001 });
    assert_eq!(c.exploration.strategy, "convergence");
    assert_eq!(c.batch_size, AgentConfig::default().batch_size);
    let err = toml::from_str::<AgentConfig>("gama = 0.9")
        .unwrap_err()
        .to_string();
    assert!(err.contains("gama"), "{err}");
}

/// A teacher's costs become its label (the cheapest action) and, with
/// `imitation_cost_scale`, margins that grow with each action's extra cost
/// up to `imitation_margin`; without the scale only the label is kept.
#[test]
fn label_costs_become_the_label_and_scaled_margins() {
    let mut env = ToyEnv::new(SMALL);
    let costs = [3.0, 1.0, 1.25, f32::INFINITY];
    for (scale, want) in [(0.5, Some([0.8, 0.0, 0.4, 0.8])), (0.0, None)] {
        let c = AgentConfig {
            imitation_weight: 1.0,
            imitation_cost_scale: scale,
            ..cfg("epsilon")
        };
        let mut agent = Agent::new(c, SMALL, 4, 100, 1).unwrap();
        agent.observe_reset(&env.reset()).unwrap();
        let (r, f, term, trunc) = env.step(0);
        agent.observe_step(0, r, &f, term, trunc).unwrap();
        agent.observe_label_costs(&costs).unwrap();
        let e = err_text(agent.observe_label_costs(&[1.0, 2.0]));
        assert!(e.contains("2 values, expected 4"), "{e}");
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0);
        let b = agent.replay().sample(1, &mut rng).unwrap();
        assert_eq!(b.labels, [1]);
        match want {
            Some(m) => assert_eq!(b.margins, m),
            None => assert!(b.margins.is_empty()),
        }
    }
}
