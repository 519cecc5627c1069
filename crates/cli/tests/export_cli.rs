//! `skyfollow export onnx | q-values | observations`: the files they write
//! and their refusals of bad input (each naming the bad value).

use std::path::Path;
use std::process::{Command, Output};

fn skyfollow(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_skyfollow"))
        .args(args)
        .current_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("../.."))
        .output()
        .unwrap()
}

fn refused(args: &[&str], wanted: &[&str]) {
    let o = skyfollow(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "skyfollow {args:?} succeeded");
    assert!(!err.contains("panicked"), "{err}");
    for w in wanted {
        assert!(err.contains(w), "stderr of {args:?} lacks {w:?}:\n{err}");
    }
}

const POLICY: &str = "models/simple.safetensors";

#[test]
fn the_policy_files_action_key_is_the_trainers() {
    assert_eq!(
        skyfollow_export::onnx::POLICY_ACTIONS_KEY,
        skyfollow_train::policies::ACTIONS_KEY
    );
}

#[test]
fn export_refuses_bad_paths_naming_them_and_what_was_expected() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("p.onnx");
    let out = out.to_str().unwrap();
    let not_policy = dir.path().join("notes.safetensors");
    std::fs::write(&not_policy, "hello").unwrap();
    let not_policy = not_policy.to_str().unwrap();
    let onnx = |policy: &str, out: &str| {
        ["export", "onnx", "--policy", policy, "--out", out].map(String::from)
    };
    let cases: [([String; 6], &[&str]); 6] = [
        (
            onnx("README.md", out),
            &[
                "--policy README.md",
                "expected a skyfollow policy file (*.safetensors",
            ],
        ),
        (
            onnx("models/none.safetensors", out),
            &["--policy models/none.safetensors", "cannot read it"],
        ),
        (
            onnx(not_policy, out),
            &["notes.safetensors", "not a safetensors file"],
        ),
        (
            onnx(POLICY, "no/such/dir/p.onnx"),
            &[
                "--out no/such/dir/p.onnx",
                "directory no/such/dir does not exist",
            ],
        ),
        (
            onnx(POLICY, "p.txt"),
            &["--out p.txt", "expected a file name ending in .onnx"],
        ),
        (
            onnx(POLICY, dir.path().to_str().unwrap()),
            &["expected a file name ending in .onnx"],
        ),
    ];
    for (args, wanted) in &cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        refused(&args, wanted);
    }
    let bad_obs = dir.path().join("obs.npy");
    std::fs::write(&bad_obs, b"\x93NUMPY\x01\x00\x46\x00{'descr': '|u1', 'fortran_order': False, 'shape': (2, 3), }          \n\0\0\0\0\0\0").unwrap();
    let q = dir.path().join("q.npy");
    refused(
        &[
            "export",
            "q-values",
            "--policy",
            POLICY,
            "--obs",
            bad_obs.to_str().unwrap(),
            "--out",
            q.to_str().unwrap(),
        ],
        &[
            "obs.npy",
            "shape [2, 3]: expected uint8 of shape [N, 4, 42, 42]",
        ],
    );
    refused(
        &[
            "export",
            "observations",
            "--policy",
            POLICY,
            "--steps",
            "0",
            "--out",
            q.to_str().unwrap(),
        ],
        &["--steps 0: expected at least 1 step"],
    );
}

#[test]
fn observations_and_q_values_are_the_policys_own() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name).display().to_string();
    let o = skyfollow(&[
        "export",
        "observations",
        "--policy",
        POLICY,
        "--world",
        "tiny",
        "--steps",
        "6",
        "--out",
        &p("obs.npy"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = skyfollow(&[
        "export",
        "q-values",
        "--policy",
        POLICY,
        "--obs",
        &p("obs.npy"),
        "--out",
        &p("q.npy"),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(report["observations"], 6);
    assert!(report["act_latency_us"].as_f64().unwrap() > 0.0);
    let obs = skyfollow_export::npy::decode(&std::fs::read(p("obs.npy")).unwrap(), "obs").unwrap();
    let q = skyfollow_export::npy::decode(&std::fs::read(p("q.npy")).unwrap(), "q").unwrap();
    assert_eq!(
        (obs.shape.clone(), q.shape.clone()),
        (vec![6, 4, 42, 42], vec![6, 17])
    );
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let (shape, n) = skyfollow_agent::Policy::file_shape(&root.join(POLICY)).unwrap();
    let policy = skyfollow_agent::Policy::load(&root.join(POLICY), shape, n).unwrap();
    let want: Vec<f32> = obs
        .data
        .chunks(shape.len())
        .flat_map(|o| policy.q_values(o).unwrap())
        .collect();
    assert_eq!(q.f32_values().unwrap(), want);
    let o = skyfollow(&[
        "export",
        "onnx",
        "--policy",
        POLICY,
        "--out",
        &p("simple.onnx"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("input `obs` [N, 4, 42, 42]") && stdout.contains("[N, 17]"),
        "{stdout}"
    );
    // ir_version = 8 is the model's first field.
    assert_eq!(std::fs::read(p("simple.onnx")).unwrap()[..2], [8, 8]);
}

#[test]
fn pack_writes_one_file_that_flies_as_the_plus_spec_and_names_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let packed = dir.path().join("sh.safetensors").display().to_string();
    let (a, b) = ("models/simple.safetensors", "models/hallway.safetensors");
    let o = skyfollow(&["pack", a, b, "--out", &packed]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("an ensemble of 2 networks"));
    // The packed file and the `+` spec fly the same episodes.
    let eval = |policy: &str| {
        let o = skyfollow(&[
            "eval",
            "--policy",
            policy,
            "--world",
            "tiny",
            "--episodes",
            "2",
            "--json",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        (v["follow_rate"].clone(), v["mean_return"].clone())
    };
    assert_eq!(eval(&packed), eval(&format!("{a}+{b}")));
    let other = dir.path().join("other.safetensors").display().to_string();
    refused(
        &["pack", a, "README.md", "--out", &other],
        &["README.md", "expected a skyfollow policy file"],
    );
    refused(
        &["pack", a, &packed, "--out", &packed],
        &["sh.safetensors", "is one of the files to pack"],
    );
    refused(
        &["pack", a, b, "--out", "x.onnx"],
        &["--out x.onnx", ".safetensors"],
    );
    refused(&["pack", a, "--out", &other], &["POLICY"]);
}
