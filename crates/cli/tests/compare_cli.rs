//! `skyfollow compare` end to end on a tiny budget, then `plot` and `record`.

use std::process::Command;

const TINY: &str = r#"
world = "tiny"
[sim]
width = 36
height = 36
[task]
max_steps = 30
[task.observation]
width = 36
height = 36
[agent]
batch_size = 8
buffer_size = 500
learning_starts = 50
train_frequency = 4
[agent.target_update]
kind = "hard"
every = 50
[train]
total_steps = 200
checkpoint_every = 100
eval_every = 0
eval_episodes = 1
"#;

fn skyfollow(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_skyfollow"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "skyfollow {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn compare_trains_every_pair_and_writes_its_files() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("tiny.toml");
    std::fs::write(&cfg, TINY).unwrap();
    let out = dir.path().join("cmp");
    let (cfg_s, out_s) = (cfg.to_str().unwrap(), out.to_str().unwrap());
    let args = [
        "compare",
        "--config",
        cfg_s,
        "--explore",
        "epsilon,convergence",
        "--seeds",
        "2",
        "--jobs",
        "2",
        "--out",
        out_s,
    ];
    let table = skyfollow(&args);
    assert!(
        table.contains("| epsilon | 2 |") && table.contains("| convergence | 2 |"),
        "{table}"
    );
    for f in ["curves.png", "curves.svg", "summary.csv", "compare.md"] {
        assert!(out.join(f).metadata().unwrap().len() > 0, "{f} missing");
    }
    for run in [
        "epsilon-s1",
        "epsilon-s2",
        "convergence-s1",
        "convergence-s2",
    ] {
        assert!(
            out.join("runs")
                .join(run)
                .join("final.safetensors")
                .exists(),
            "{run} not trained"
        );
    }
    let csv = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3, "{csv}");
    // Running it again keeps the finished runs (resumable) and gives the same table.
    let before = std::fs::read(out.join("runs/epsilon-s1/metrics.csv")).unwrap();
    assert_eq!(skyfollow(&args), table);
    assert_eq!(
        std::fs::read(out.join("runs/epsilon-s1/metrics.csv")).unwrap(),
        before
    );

    // plot over existing runs, and a recording of one trained policy.
    let plot_dir = dir.path().join("plot");
    skyfollow(&[
        "plot",
        out.join("runs").to_str().unwrap(),
        "--out",
        plot_dir.to_str().unwrap(),
    ]);
    assert!(plot_dir.join("curves.png").exists());
    let gif = dir.path().join("ep.gif");
    let policy = out.join("runs/epsilon-s1/final.safetensors");
    skyfollow(&[
        "record",
        "--policy",
        policy.to_str().unwrap(),
        "--config",
        cfg_s,
        "--steps",
        "5",
        "--out",
        gif.to_str().unwrap(),
    ]);
    assert!(gif.metadata().unwrap().len() > 1000);

    // Without --config, eval takes the observation shape (36x36, not the
    // default 84x84) from the policy file and gives the same numbers as with
    // the training config's camera and observation.
    let eval = |extra: &[&str]| {
        let mut args = vec![
            "eval",
            "--policy",
            policy.to_str().unwrap(),
            "--world",
            "tiny",
            "--episodes",
            "2",
            "--json",
        ];
        args.extend_from_slice(extra);
        let v: serde_json::Value = serde_json::from_str(&skyfollow(&args)).unwrap();
        (
            v["mean_return"].as_f64().unwrap(),
            v["mean_length"].as_f64().unwrap(),
        )
    };
    let fitted = eval(&[]);
    let shaped = dir.path().join("shape.toml");
    std::fs::write(
        &shaped,
        "[sim]\nwidth = 36\nheight = 36\n[task.observation]\nwidth = 36\nheight = 36\n",
    )
    .unwrap();
    assert_eq!(fitted, eval(&["--config", shaped.to_str().unwrap()]));
    // A config that leaves the shape unset (as configs/guard.toml does)
    // still takes it from the policy file.
    let other = dir.path().join("other.toml");
    std::fs::write(&other, "[guard]\nenabled = false\n").unwrap();
    assert_eq!(fitted, eval(&["--config", other.to_str().unwrap()]));
}
