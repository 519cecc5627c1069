//! Inputs a user can write that once made `skyfollow` hang, abort on a huge
//! allocation or print a library backtrace (issue 18): each must now fail
//! at once with a message naming the key and the limit.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Runs `skyfollow args`, killing it after `limit` (so a regression fails the
/// test instead of hanging it); returns (success, stderr).
fn run_within(args: &[&str], env: &[(&str, &str)], limit: Duration) -> (bool, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_skyfollow"))
        .args(args)
        .envs(env.iter().copied())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let out = child.wait_with_output().unwrap();
            return (
                status.success(),
                String::from_utf8_lossy(&out.stderr).into_owned(),
            );
        }
        if start.elapsed() > limit {
            child.kill().unwrap();
            let _ = child.wait();
            panic!("skyfollow {args:?} still running after {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn repo_file(path: &str) -> String {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path);
    std::fs::read_to_string(p).unwrap()
}

/// Writes `text` to `name` in a fresh temporary directory.
fn write_temp(name: &str, text: &str) -> (tempfile::TempDir, String) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    std::fs::write(&path, text).unwrap();
    (dir, path.display().to_string())
}

fn fails_fast_naming(args: &[&str], env: &[(&str, &str)], wanted: &[&str]) -> String {
    let (ok, err) = run_within(args, env, Duration::from_secs(60));
    assert!(!ok, "skyfollow {args:?} succeeded");
    for w in wanted {
        assert!(err.contains(w), "stderr lacks {w:?}:\n{err}");
    }
    err
}

/// `preview` of the shipped world `file` with `from` replaced by `to` (once)
/// fails at once naming `wanted` (it used to spin for minutes).
fn preview_refuses(file: &str, from: &str, to: &str, wanted: &[&str]) {
    let text = repo_file(file).replacen(from, to, 1);
    assert!(text.contains(to), "{file} has no {from:?}");
    let (dir, world) = write_temp("world.toml", &text);
    let out = dir.path().join("p.png").display().to_string();
    fails_fast_naming(&["preview", "--world", &world, "--out", &out], &[], wanted);
}

#[test]
fn preview_of_a_world_with_a_4e9_metre_box_is_an_error() {
    preview_refuses(
        "worlds/hallway.toml",
        "size = [0.8, 0.4, 3.0]",
        "size = [4294967296, 0.4, 3.0]",
        &["box[0]", "size[0]", "at most 40.6 m"],
    );
}

#[test]
fn preview_of_a_world_with_a_4e9_metre_stair_is_an_error() {
    preview_refuses(
        "worlds/simple.toml",
        "width = 2.2",
        "width = 4294967296",
        &["stair[0]", "width", "at most 24.6 m"],
    );
}

/// `eval` with the config `text` fails at once naming `key` and the limit,
/// without the allocation failure it used to abort with.
fn eval_refuses(text: &str, key: &str) {
    let (_dir, cfg) = write_temp("c.toml", text);
    let err = fails_fast_naming(
        &[
            "eval",
            "--policy",
            "random",
            "--episodes",
            "1",
            "--config",
            &cfg,
        ],
        &[],
        &[key, "4096"],
    );
    assert!(!err.contains("memory allocation"), "{err}");
}

#[test]
fn eval_with_a_4e9_pixel_camera_is_an_error_not_an_abort() {
    eval_refuses("[sim]\nwidth = 42\nheight = 4294967296\n", "sim.height");
}

#[test]
fn eval_with_a_4e9_pixel_observation_is_an_error_not_an_abort() {
    // What aborted with "memory allocation of 180388626432 bytes failed".
    eval_refuses(
        "[task.observation]\nwidth = 42\nheight = 4294967296\n",
        "task.observation.height",
    );
}

#[test]
fn train_with_a_16x16_observation_names_the_key_without_a_backtrace() {
    let (dir, cfg) = write_temp(
        "c.toml",
        "world = \"tiny\"\n[sim]\nwidth = 16\nheight = 16\n[task.observation]\nwidth = 16\nheight = 16\n",
    );
    let run_dir = dir.path().join("run").display().to_string();
    // RUST_BACKTRACE is what made candle attach its backtrace.
    let err = fails_fast_naming(
        &[
            "train",
            "--config",
            &cfg,
            "--run-dir",
            &run_dir,
            "--steps",
            "10",
        ],
        &[("RUST_BACKTRACE", "1")],
        &["task.observation", "at least 36"],
    );
    assert!(
        !err.contains("backtrace") && !err.contains(" at /") && err.lines().count() <= 3,
        "a backtrace came with the message:\n{err}"
    );
}

#[test]
fn a_bad_teacher_imitation_or_centre_y_names_the_key_value_and_what_was_expected() {
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().join("run").display().to_string();
    for (set, wanted) in [
        (
            "train.teacher=\"oracle\"",
            ["train.teacher", "oracle", "servo"],
        ),
        (
            "train.teacher_probability=1.5",
            ["train.teacher_probability", "1.5", "fraction"],
        ),
        (
            "task.reward.centre_y=2.0",
            ["task.reward.centre_y", "2", "0 (top) to 1"],
        ),
        (
            "train.teacher_labels=\"all\"",
            ["train.teacher_labels", "all", "every-step"],
        ),
        (
            "agent.imitation_weight=-1.0",
            ["agent.imitation_weight", "-1", "positive number"],
        ),
    ] {
        fails_fast_naming(
            &[
                "train",
                "--world",
                "tiny",
                "--set",
                set,
                "--run-dir",
                &run_dir,
            ],
            &[],
            &wanted,
        );
    }
}
