//! Resume is exact: N steps in one go == N/2, stop, resume for the rest.

use skyfollow_train::{resume, start, RunConfig, TrainOptions};

fn small_config() -> RunConfig {
    let mut cfg = RunConfig {
        world: "tiny".into(),
        seed: 7,
        ..RunConfig::default()
    };
    cfg.sim.width = 36;
    cfg.sim.height = 36;
    cfg.task.observation.width = 36;
    cfg.task.observation.height = 36;
    cfg.task.max_steps = 40;
    cfg.agent.batch_size = 8;
    cfg.agent.buffer_size = 1_000;
    cfg.agent.learning_starts = 40;
    cfg.agent.train_frequency = 2;
    cfg.agent.save_replay = true;
    cfg.agent.target_update = skyfollow_agent::TargetUpdate::Hard { every: 50 };
    cfg.train.total_steps = 240;
    cfg.train.checkpoint_every = 60;
    cfg.train.eval_every = 120;
    cfg.train.eval_episodes = 1;
    cfg
}

/// [`small_config`] with the servo as teacher: it flies the episodes that
/// start in the first `fraction` of the run, each with `probability`.
fn servo_taught(fraction: f64, probability: f64) -> RunConfig {
    let mut cfg = small_config();
    cfg.train.teacher = "servo".into();
    cfg.train.teacher_fraction = fraction;
    cfg.train.teacher_probability = probability;
    cfg
}

fn run_pair(strategy: &str) {
    let mut cfg = small_config();
    cfg.agent.exploration.strategy = strategy.into();
    check_exact(cfg, strategy);
}

fn check_exact(cfg: RunConfig, strategy: &str) {
    let dir = tempfile::tempdir().unwrap();
    let one = dir.path().join("one");
    let two = dir.path().join("two");

    let a = start(&one, cfg.clone(), TrainOptions::default()).unwrap();
    assert!(a.finished);

    // Stop mid-episode (130 is not a multiple of max_steps), then resume.
    let b = start(
        &two,
        cfg.clone(),
        TrainOptions {
            stop_at: Some(130),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(!b.finished);
    assert_eq!(b.steps, 130);
    let b = resume(&two, TrainOptions::default()).unwrap();
    assert!(b.finished);
    assert_eq!(a.steps, b.steps);
    assert_eq!(a.episodes, b.episodes);

    for f in [
        "final.safetensors",
        "metrics.csv",
        "evals.csv",
        "best.safetensors",
    ] {
        let x = std::fs::read(one.join(f)).unwrap();
        let y = std::fs::read(two.join(f)).unwrap();
        assert!(x == y, "{f} differs after resume ({strategy})");
    }
    let rows = skyfollow_train::metrics::read_metrics(&one.join("metrics.csv")).unwrap();
    assert!(
        rows.len() >= 5,
        "expected several episodes, got {}",
        rows.len()
    );
    assert!(
        rows.iter().any(|r| r.loss.is_finite()),
        "no updates happened"
    );
}

#[test]
fn resume_is_exact_with_epsilon() {
    run_pair("epsilon");
}

#[test]
fn resume_is_exact_with_convergence() {
    run_pair("convergence");
}

/// A teacher (the servo) flies the episodes that start in its window; the
/// agent the rest; resume stays exact with one mid-episode.
#[test]
fn teacher_episodes_are_marked_and_resume_is_exact() {
    let cfg = servo_taught(0.5, 1.0);
    check_exact(cfg.clone(), "epsilon with a teacher");
    let dir = tempfile::tempdir().unwrap();
    start(dir.path(), cfg, TrainOptions::default()).unwrap();
    let rows = skyfollow_train::metrics::read_metrics(&dir.path().join("metrics.csv")).unwrap();
    let mut start_step = 0;
    for r in &rows {
        assert_eq!(
            r.teacher,
            start_step < 120,
            "episode starting at step {start_step}"
        );
        start_step = r.step;
    }
    assert!(rows.iter().any(|r| r.teacher) && rows.iter().any(|r| !r.teacher));
}

/// The imitation term with every step labelled (DAgger-style): resume
/// stays exact (the teacher's state follows the replayed episode).
#[test]
fn every_step_labels_with_imitation_resume_exactly() {
    let mut cfg = servo_taught(0.8, 0.3);
    cfg.train.teacher_labels = "every-step".into();
    cfg.agent.imitation_weight = 1.0;
    check_exact(cfg, "every-step labels");
}

#[test]
fn refuses_to_overwrite_a_run_and_names_resume() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = small_config();
    cfg.train.total_steps = 20;
    cfg.train.eval_every = 0;
    start(dir.path(), cfg.clone(), TrainOptions::default()).unwrap();
    let e = start(dir.path(), cfg, TrainOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("--resume"), "{e}");
}

#[test]
fn same_seed_same_run() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = small_config();
    let a = dir.path().join("a");
    let b = dir.path().join("b");
    start(&a, cfg.clone(), TrainOptions::default()).unwrap();
    start(&b, cfg, TrainOptions::default()).unwrap();
    for f in ["metrics.csv", "final.safetensors"] {
        assert!(
            std::fs::read(a.join(f)).unwrap() == std::fs::read(b.join(f)).unwrap(),
            "{f} differs between two runs of one seed"
        );
    }
}

/// The default `save_replay = false`: a run stopped mid-episode resumes and
/// finishes (the buffer is refilled from the episode in flight), though not
/// bit for bit.
#[test]
fn resume_without_a_saved_replay_finishes() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = small_config();
    cfg.agent.save_replay = false;
    let b = start(
        dir.path(),
        cfg,
        TrainOptions {
            stop_at: Some(130),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(!b.finished);
    let b = resume(dir.path(), TrainOptions::default()).unwrap();
    assert!(b.finished);
    assert_eq!(b.steps, 240);
    let rows = skyfollow_train::metrics::read_metrics(&dir.path().join("metrics.csv")).unwrap();
    assert!(
        rows.iter().rev().take(2).any(|r| r.loss.is_finite()),
        "no updates after the resume"
    );
}

/// `extend` lets a finished run go on to a larger total, and refuses one
/// below where the run stands, naming the value.
#[test]
fn an_extended_run_goes_on_to_its_new_total() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let a = start(&run, small_config(), TrainOptions::default()).unwrap();
    assert!(a.finished);
    assert_eq!(a.steps, 240);
    let err = skyfollow_train::extend(&run, 100).unwrap_err().to_string();
    assert!(
        err.contains("--steps") && err.contains("100") && err.contains("240"),
        "{err}"
    );
    skyfollow_train::extend(&run, 360).unwrap();
    let b = resume(&run, TrainOptions::default()).unwrap();
    assert!(b.finished);
    assert_eq!(b.steps, 360);
    let cfg = RunConfig::load(&run.join("config.toml")).unwrap();
    assert_eq!(cfg.train.total_steps, 360);
    let rows = skyfollow_train::metrics::read_metrics(&run.join("metrics.csv")).unwrap();
    // Episodes went on being logged past the old end (the one in flight at
    // 360 is not a row).
    let last = rows.last().unwrap().step;
    assert!(
        last > 240 && last <= 360,
        "last logged episode ended at {last}"
    );
}

/// A pass-under servo teacher without a climb-in-place action is refused
/// before the run directory is made (it would quietly be the plain servo).
#[test]
fn a_pass_under_teacher_without_climbing_in_place_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let mut cfg = servo_taught(1.0, 0.5);
    cfg.servo.pass_under = true;
    let err = format!(
        "{:#}",
        start(&run, cfg, TrainOptions::default()).unwrap_err()
    );
    assert!(
        err.contains("servo.pass_under") && err.contains("actions-17"),
        "{err}"
    );
    assert!(!run.exists());
}

/// Mirror augmentation draws from the agent's saved sampling stream, so a
/// run with it resumes exactly too.
#[test]
fn mirrored_learning_resumes_exactly() {
    let mut cfg = servo_taught(0.8, 0.3);
    cfg.train.teacher_labels = "every-step".into();
    cfg.agent.imitation_weight = 1.0;
    cfg.agent.mirror_probability = 0.5;
    check_exact(cfg, "mirror");
}

/// Both shipped tables are symmetric in yaw rate; a turn without its twin
/// is refused with the action named.
#[test]
fn mirror_twins_pair_the_turns() {
    use skyfollow_task::ActionSpec;
    for table in [ActionSpec::article_table(), ActionSpec::backward_table()] {
        let twin = skyfollow_train::mirror_twins(&table).unwrap();
        for (a, &t) in twin.iter().enumerate() {
            assert_eq!(twin[t as usize] as usize, a);
            assert_eq!(table[t as usize].yaw_rate_deg, -table[a].yaw_rate_deg);
        }
    }
    let mut table = ActionSpec::article_table();
    table.push(ActionSpec {
        forward: 1.5,
        vertical: 0.0,
        yaw_rate_deg: 10.0,
    });
    let err = skyfollow_train::mirror_twins(&table)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("mirror_probability") && err.contains("action 8"),
        "{err}"
    );
}
