use super::err_text;
use crate::explore::{from_config, Exploration, FixedQ, Vdbe};
use crate::ExplorationConfig;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A fixed Q source with these Q values and convergence errors.
fn fixed_q(q: &[f32], errors: &[f32]) -> FixedQ {
    FixedQ {
        q: q.to_vec(),
        errors: errors.to_vec(),
    }
}

fn cfg(strategy: &str) -> ExplorationConfig {
    ExplorationConfig {
        strategy: strategy.into(),
        ..ExplorationConfig::default()
    }
}

/// The strategy `c` names over a run of `total_steps`.
fn explorer(total_steps: u64, c: ExplorationConfig) -> Box<dyn Exploration> {
    from_config(&c, total_steps).unwrap()
}

fn diag(e: &dyn Exploration, name: &str) -> f64 {
    e.diagnostics()
        .into_iter()
        .find(|(n, _)| *n == name)
        .unwrap()
        .1
}

#[test]
fn epsilon_decays_linearly_and_explores_at_that_rate() {
    let mut e = explorer(
        1000,
        ExplorationConfig {
            epsilon_start: 1.0,
            epsilon_end: 0.1,
            epsilon_fraction: 0.5,
            ..cfg("epsilon")
        },
    );
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut q = fixed_q(&[0.0, 3.0, 1.0], &[]);
    e.choose(250, 3, &mut q, &mut rng).unwrap();
    assert!((diag(&*e, "epsilon") - 0.55).abs() < 1e-12);
    e.reset_window();
    let mut greedy = 0;
    for _ in 0..2000 {
        let c = e.choose(900, 3, &mut q, &mut rng).unwrap();
        assert!(
            c.explored || c.action == 1,
            "non-exploratory actions are greedy"
        );
        greedy += (!c.explored) as usize;
    }
    assert!((diag(&*e, "epsilon") - 0.1).abs() < 1e-12);
    let frac = diag(&*e, "explore_fraction");
    assert!(
        (0.07..0.13).contains(&frac),
        "explored {frac} at epsilon 0.1"
    );
    assert_eq!(greedy, 2000 - (frac * 2000.0).round() as usize);
}

#[test]
fn vdbe_moves_epsilon_towards_f_of_td() {
    let mut e = explorer(
        1000,
        ExplorationConfig {
            epsilon_start: 1.0,
            vdbe_delta: 0.2,
            vdbe_sigma: 1.0,
            ..cfg("adaptive-epsilon")
        },
    );
    // f(0) = 0: small errors pull epsilon down geometrically.
    e.observe_td_errors(&[0.0, 0.0]);
    assert!((diag(&*e, "epsilon") - 0.8).abs() < 1e-12);
    // Large errors push it back up: f(|TD|) -> 1; TD sign does not matter.
    let f = Vdbe::f(-3.0, 1.0);
    assert!((f - (1.0 - (-3f64).exp()) / (1.0 + (-3f64).exp())).abs() < 1e-12);
    e.observe_td_errors(&[3.0, -3.0]);
    assert!((diag(&*e, "epsilon") - (0.2 * f + 0.8 * 0.8)).abs() < 1e-6);
    // Epsilon 0 => always greedy.
    for _ in 0..200 {
        e.observe_td_errors(&[0.0]);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut q = fixed_q(&[0.0, 0.0, 5.0], &[]);
    for _ in 0..100 {
        assert_eq!(e.choose(0, 3, &mut q, &mut rng).unwrap().action, 2);
    }
}

#[test]
fn convergence_picks_only_unconverged_actions_before_t_prime_then_greedy() {
    let mut e = explorer(
        100,
        ExplorationConfig {
            convergence_fraction: 0.5,
            convergence_delta: 0.5,
            convergence_scale: Some(1.0),
            ..cfg("convergence")
        },
    );
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    // Actions 1 and 3 unconverged (error >= 0.5); greedy is 0.
    let mut q = fixed_q(&[9.0, 0.0, 1.0, 2.0], &[0.1, 0.9, 0.2, 0.5]);
    let mut seen = [0usize; 4];
    for _ in 0..400 {
        let ch = e.choose(10, 4, &mut q, &mut rng).unwrap();
        assert!(ch.explored);
        seen[ch.action] += 1;
    }
    assert_eq!(
        seen[0] + seen[2],
        0,
        "converged actions never drawn: {seen:?}"
    );
    assert!(
        seen[1] > 150 && seen[3] > 150,
        "both unconverged actions drawn: {seen:?}"
    );
    assert!((diag(&*e, "mean_convergence_error") - 0.425).abs() < 1e-6);
    // All converged: greedy.
    let mut all = fixed_q(&[0.0, 0.0, 4.0, 1.0], &[0.1; 4]);
    let ch = e.choose(10, 4, &mut all, &mut rng).unwrap();
    assert_eq!((ch.action, ch.explored), (2, false));
    // After T' = 50 steps: greedy even with unconverged actions.
    let ch = e.choose(50, 4, &mut q, &mut rng).unwrap();
    assert_eq!((ch.action, ch.explored), (0, false));
}

#[test]
fn convergence_running_scale_normalises_and_zero_scale_explores() {
    let mut e = explorer(
        100,
        ExplorationConfig {
            convergence_delta: 1.5,
            convergence_scale_momentum: 0.0,
            ..cfg("convergence")
        },
    );
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    // Networks identical (all errors 0, scale 0): nothing learned yet, explore.
    let mut zero = fixed_q(&[1.0, 0.0], &[0.0, 0.0]);
    assert!(e.choose(0, 2, &mut zero, &mut rng).unwrap().explored);
    // Errors scaled by 1000: with momentum 0 the scale is the mean (1000), so
    // normalised errors are 0.2 and 1.8: only action 1 is unconverged.
    let mut q = fixed_q(&[5.0, 0.0], &[200.0, 1800.0]);
    for _ in 0..50 {
        let ch = e.choose(1, 2, &mut q, &mut rng).unwrap();
        assert_eq!((ch.action, ch.explored), (1, true));
    }
}

#[test]
fn exploration_state_round_trips_and_bad_names_are_named() {
    let mut e = explorer(10, cfg("adaptive-epsilon"));
    e.observe_td_errors(&[0.3]);
    let mut f = explorer(10, cfg("adaptive-epsilon"));
    f.load_state(&e.state()).unwrap();
    assert_eq!(e.diagnostics(), f.diagnostics());
    let err = err_text(from_config(&cfg("softmax"), 10));
    assert!(
        err.contains("\"softmax\"") && err.contains("epsilon, adaptive-epsilon, convergence"),
        "{err}"
    );
}
