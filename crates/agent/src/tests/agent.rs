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

#[test]
fn the_weight_average_is_the_saved_policy_and_resumes_exactly() {
    const N: u64 = 24;
    let averaged = |tau| AgentConfig {
        average_tau: tau,
        ..cfg("epsilon")
    };
    let obs = |env: &ToyEnv| env.stack.clone();
    let q_of_saved = |agent: &Agent, o: &[u8]| {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.safetensors");
        agent.save_weights(&path).unwrap();
        Policy::load(&path, SMALL, 4).unwrap().q_values(o).unwrap()
    };
    // tau = 1: the average is the online network after every update.
    let mut agent = Agent::new(averaged(1.0), SMALL, 4, N, 5).unwrap();
    let mut env = ToyEnv::new(SMALL);
    run(&mut agent, &mut env, 0, N, &mut true);
    let o = obs(&env);
    let online = agent.q_values(&o).unwrap();
    assert_eq!(q_of_saved(&agent, &o), online);
    let avg = agent.averaged_policy().unwrap().unwrap();
    assert_eq!(avg.q_values(&o).unwrap(), online);

    // A slow average lags the online network: it is what the file holds.
    let mut whole = Agent::new(averaged(0.05), SMALL, 4, N, 5).unwrap();
    let mut env = ToyEnv::new(SMALL);
    run(&mut whole, &mut env, 0, N, &mut true);
    let o = obs(&env);
    let saved = q_of_saved(&whole, &o);
    assert_ne!(saved, whole.q_values(&o).unwrap());
    assert_eq!(
        saved,
        whole
            .averaged_policy()
            .unwrap()
            .unwrap()
            .q_values(&o)
            .unwrap()
    );
    // Off: no average, the file holds the online network.
    let plain = Agent::new(cfg("epsilon"), SMALL, 4, N, 5).unwrap();
    assert!(plain.averaged_policy().unwrap().is_none());

    // Interrupted half-way and resumed: the same average.
    let mut first = Agent::new(averaged(0.05), SMALL, 4, N, 5).unwrap();
    let mut env = ToyEnv::new(SMALL);
    let mut reset = true;
    run(&mut first, &mut env, 0, N / 2, &mut reset);
    let dir = tempfile::tempdir().unwrap();
    first.save_checkpoint(dir.path()).unwrap();
    let mut second = Agent::new(averaged(0.05), SMALL, 4, N, 5).unwrap();
    second.load_checkpoint(dir.path()).unwrap();
    run(&mut second, &mut env, N / 2, N, &mut reset);
    assert_eq!(q_of_saved(&second, &o), saved);

    let err = err_text(Agent::new(averaged(1.5), SMALL, 4, N, 5));
    assert!(err.contains("average_tau") && err.contains("1.5"), "{err}");
}

#[test]
fn a_packed_ensemble_holds_its_members_and_refuses_strangers() {
    use crate::ensemble::{pack, ENSEMBLE_FORMAT};
    let dir = tempfile::tempdir().unwrap();
    let mut env = ToyEnv::new(SMALL);
    let mut sources = Vec::new();
    for seed in [1, 2, 3] {
        let mut agent = Agent::new(cfg("epsilon"), SMALL, 4, 20, seed).unwrap();
        agent.set_policy_metadata("actions", "[1, 2, 3, 4]".into());
        run(&mut agent, &mut env, 0, 10, &mut true);
        let path = dir.path().join(format!("s{seed}.safetensors"));
        agent.save_weights(&path).unwrap();
        sources.push((std::fs::read(&path).unwrap(), path.display().to_string()));
    }
    let out = dir.path().join("ens.safetensors");
    assert_eq!(pack(&sources[..2], &out).unwrap(), 2);
    let bytes = std::fs::read(&out).unwrap();
    let meta = crate::io::load_metadata(&out).unwrap();
    assert_eq!(meta["format"], ENSEMBLE_FORMAT);
    assert_eq!(meta["members"], "2");
    assert_eq!(meta["actions"], "[1, 2, 3, 4]");
    assert_eq!(Policy::file_shape(&out).unwrap(), (SMALL, 4));
    let members = Policy::members_from_bytes(&bytes, "ens", SMALL, 4).unwrap();
    let obs = env.stack.clone();
    for (m, (src, _)) in members.iter().zip(&sources) {
        let alone = Policy::from_bytes(src, "src", SMALL, 4).unwrap();
        assert_eq!(m.q_values(&obs).unwrap(), alone.q_values(&obs).unwrap());
    }
    // A single reader is told what the file is instead of flying one member.
    let err = err_text(Policy::from_bytes(&bytes, "ens", SMALL, 4));
    assert!(err.contains("ensemble of 2"), "{err}");
    // An ensemble packs with more files: its members join one by one.
    let more = dir.path().join("more.safetensors");
    let with = [(bytes.clone(), "ens".to_string()), sources[2].clone()];
    assert_eq!(pack(&with, &more).unwrap(), 3);
    // Members must agree on the shape and the action table; at least two.
    let mut other = Agent::new(cfg("epsilon"), SMALL, 5, 20, 1).unwrap();
    other.set_policy_metadata("actions", "[1, 2, 3, 4, 5]".into());
    let path = dir.path().join("five.safetensors");
    other.save_weights(&path).unwrap();
    let five = (
        std::fs::read(&path).unwrap(),
        "five.safetensors".to_string(),
    );
    let err = err_text(pack(&[sources[0].clone(), five], &more));
    assert!(
        err.contains("five.safetensors") && err.contains("5 actions"),
        "{err}"
    );
    let mut relabelled = Agent::new(cfg("epsilon"), SMALL, 4, 20, 1).unwrap();
    relabelled.set_policy_metadata("actions", "[4, 3, 2, 1]".into());
    relabelled.save_weights(&path).unwrap();
    let swapped = (
        std::fs::read(&path).unwrap(),
        "swapped.safetensors".to_string(),
    );
    let err = err_text(pack(&[sources[0].clone(), swapped], &more));
    assert!(
        err.contains("swapped.safetensors") && err.contains("action table"),
        "{err}"
    );
    let err = err_text(pack(&sources[..1], &more));
    assert!(err.contains("1 networks to pack"), "{err}");
    // A damaged member count is named.
    let mut meta = meta.clone();
    meta.insert("members".into(), "40".into());
    let (t, _) = crate::io::f32_tensors_from_bytes(&bytes, "ens").unwrap();
    let named: crate::io::NamedF32 = t.into_iter().map(|(n, (s, d))| (n, s, d)).collect();
    crate::io::save_f32_tensors(&more, &named, meta).unwrap();
    let err = err_text(Policy::load_members(&more, SMALL, 4));
    assert!(err.contains("`members` = \"40\""), "{err}");
}
