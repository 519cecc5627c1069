//! `skyfollow detect`, `skyfollow models` and `skyfollow bench detect` as a
//! user runs them.

use std::path::Path;
use std::process::{Command, Output};

use serde_json::Value;

fn skyfollow(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_skyfollow"))
        .args(args)
        .current_dir(cwd)
        // The tests choose their models directory themselves: the default
        // one (the per-user cache) is an empty folder of the test's, so a
        // model fetched on this machine does not change what they see.
        .env_remove("SKYFOLLOW_MODELS")
        .env("XDG_CACHE_HOME", cwd.join("empty-cache"))
        .output()
        .expect("the binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Checks that the command failed, naming every one of `words` on stderr.
fn assert_refused(o: &Output, words: &[&str]) {
    let err = stderr(o);
    assert!(!o.status.success(), "{err}");
    assert!(words.iter().all(|w| err.contains(w)), "{err}");
}

#[test]
fn detectors_that_need_the_simulator_or_do_not_exist_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let o = skyfollow(
        &["detect", "--detector", "ground-truth", "a.png"],
        dir.path(),
    );
    assert_refused(&o, &["segmentation", "--detector ssdlite"]);
    let o = skyfollow(&["detect", "--detector", "yolo", "a.png"], dir.path());
    assert_refused(&o, &["unknown detector \"yolo\""]);
    let o = skyfollow(&["detect", "--engine", "onnx", "a.png"], dir.path());
    assert_refused(
        &o,
        &["unknown engine \"onnx\": expected tract or onnxruntime"],
    );
}

#[test]
fn ssdlite_without_its_model_or_feature_says_what_to_do() {
    let dir = tempfile::tempdir().unwrap();
    let o = skyfollow(&["detect", "a.png"], dir.path());
    // (`detect` runs the engine the build has; onnxruntime's model comes
    // from the same fetch, converted.)
    let want = if cfg!(any(feature = "ssdlite", feature = "onnxruntime")) {
        "skyfollow models fetch ssdlite"
    } else {
        "--features ssdlite"
    };
    assert_refused(&o, &[want]);
}

#[test]
fn unknown_models_are_listed_and_list_shows_where_models_go() {
    let dir = tempfile::tempdir().unwrap();
    let o = skyfollow(&["models", "fetch", "yolo"], dir.path());
    assert_refused(&o, &["unknown model \"yolo\": expected one of ssdlite"]);
    // The default directory is the per-user cache, wherever the command runs.
    let cache = dir.path().join("xdg");
    let o = Command::new(env!("CARGO_BIN_EXE_skyfollow"))
        .args(["models", "list"])
        .current_dir(dir.path())
        .env_remove("SKYFOLLOW_MODELS")
        .env("XDG_CACHE_HOME", &cache)
        .output()
        .unwrap();
    assert!(o.status.success());
    let out = String::from_utf8_lossy(&o.stdout);
    let want = cache.join("skyfollow/models/ssdlite/frozen_inference_graph.pb");
    assert!(
        out.contains("ssdlite") && out.contains("missing") && out.contains(want.to_str().unwrap()),
        "{out}"
    );
    // $SKYFOLLOW_MODELS and --models-dir override it.
    let o = Command::new(env!("CARGO_BIN_EXE_skyfollow"))
        .args(["models", "list"])
        .current_dir(dir.path())
        .env("SKYFOLLOW_MODELS", dir.path().join("env"))
        .env("XDG_CACHE_HOME", &cache)
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&o.stdout).contains("env/ssdlite/"));
    let o = skyfollow(&["models", "list", "--models-dir", "flag"], dir.path());
    assert!(String::from_utf8_lossy(&o.stdout).contains("flag/ssdlite/"));
}

#[test]
fn bench_detect_prints_one_json_object() {
    let dir = tempfile::tempdir().unwrap();
    let models = skyfollow_detect::models::models_dir(None);
    let models = models.to_str().unwrap();
    let o = skyfollow(
        &[
            "bench",
            "detect",
            "--json",
            "--frames",
            "2",
            "--warmup",
            "0",
            "--width",
            "64",
            "--height",
            "48",
            "--models-dir",
            models,
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["bench"], "detect");
    assert_eq!(v["input"]["width"], 64);
    let ran = v["results"].as_array().unwrap();
    let skipped = v["skipped"].as_array().unwrap();
    let find = |list: &[Value], name: &str| list.iter().find(|r| r["detector"] == name).cloned();
    // ground-truth always runs (on a simulator frame); ssdlite runs with the
    // feature and its model, and is listed as skipped otherwise.
    assert_eq!(ran.len() + skipped.len(), 2, "{v}");
    let gt = find(ran, "ground-truth").expect("ground-truth timed");
    assert_eq!(gt["frames"], 2);
    assert_eq!(
        gt["detections"], 1,
        "the person is in view after takeoff: {v}"
    );
    // (`bench detect` without --world runs the engine `detect` does.)
    let engine = skyfollow_detect::engine::EngineKind::built();
    let runnable = engine.available()
        && skyfollow_detect::models::model_path(&skyfollow_detect::models::SSDLITE, None)
            .with_file_name(engine.file_name())
            .is_file()
        && (engine == skyfollow_detect::engine::EngineKind::Tract
            || std::env::var_os("ORT_DYLIB_PATH").is_some());
    if runnable {
        let ssd = find(ran, "ssdlite").expect("ssdlite timed");
        assert_eq!(ssd["frames"], 2);
        assert!(ssd["mean_ms"].as_f64().unwrap() > 0.0);
    } else {
        assert!(find(skipped, "ssdlite").is_some(), "{v}");
    }
}

/// With either engine: tract when built, else onnxruntime
/// (`scripts/test-ssdlite.sh` runs it so, without tract's long build).
#[cfg(any(feature = "ssdlite", feature = "onnxruntime"))]
#[test]
fn detect_writes_json_and_annotated_pictures() {
    use skyfollow_detect::testing::{photo, ssdlite_setup};
    let (Some((model, config)), Some(astronaut), Some(coffee)) =
        (ssdlite_setup(), photo("astronaut.png"), photo("coffee.png"))
    else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("annotated");
    let o = skyfollow(
        &[
            "detect",
            "--detector",
            "ssdlite",
            "--model",
            model.to_str().unwrap(),
            "--engine",
            config.engine.config_name(),
            "--json",
            "--out-dir",
            out.to_str().unwrap(),
            astronaut.to_str().unwrap(),
            coffee.to_str().unwrap(),
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    let images = v["images"].as_array().unwrap();
    assert_eq!(images.len(), 2);
    assert_eq!(
        (images[0]["width"].as_u64(), images[0]["height"].as_u64()),
        (Some(512), Some(512))
    );
    let people = images[0]["detections"].as_array().unwrap();
    assert_eq!(people.len(), 1, "{v}");
    assert_eq!(people[0]["class"], "person");
    assert!(people[0]["score"].as_f64().unwrap() > 0.5);
    let b: Vec<f64> = people[0]["box"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!(
        b.len() == 4 && b.iter().all(|x| (0.0..=1.0).contains(x)) && b[0] < b[2] && b[1] < b[3],
        "{b:?}"
    );
    assert!(
        images[1]["detections"].as_array().unwrap().is_empty(),
        "{v}"
    );

    // The annotated copy is the picture, with the box drawn in.
    let original = skyfollow_viz::image_io::load_rgb(&astronaut).unwrap();
    let annotated =
        skyfollow_viz::image_io::load_rgb(&out.join("astronaut.detections.png")).unwrap();
    assert_eq!((annotated.width, annotated.height), (512, 512));
    let x = (b[0] * 512.0).round() as usize + 1;
    let y = ((b[1] + b[3]) / 2.0 * 512.0) as usize;
    let px = |img: &skyfollow_sim::Image<u8>| [img.at(x, y, 0), img.at(x, y, 1), img.at(x, y, 2)];
    assert_eq!(px(&annotated), skyfollow_viz::annotate::BOX_COLOUR);
    assert_ne!(px(&original), skyfollow_viz::annotate::BOX_COLOUR);
    assert!(out.join("coffee.detections.png").is_file());
}

#[test]
fn eval_record_and_train_take_ssdlite_and_say_what_it_needs() {
    let dir = tempfile::tempdir().unwrap();
    let models = dir.path().join("no-models");
    let runs = dir.path().join("runs");
    let want = if cfg!(feature = "ssdlite") {
        "skyfollow models fetch ssdlite"
    } else {
        "--features ssdlite"
    };
    let commands: [Vec<&str>; 3] = [
        vec!["eval", "--policy", "servo", "--episodes", "1"],
        vec!["record", "--policy", "servo", "--out", "r.gif"],
        vec![
            "train",
            "--steps",
            "10",
            "--run-dir",
            runs.to_str().unwrap(),
        ],
    ];
    for args in commands {
        let mut args = args.clone();
        args.extend(["--world", "tiny", "--detector", "ssdlite"]);
        let o = Command::new(env!("CARGO_BIN_EXE_skyfollow"))
            .args(&args)
            .current_dir(dir.path())
            .env("SKYFOLLOW_MODELS", &models)
            .output()
            .unwrap();
        assert!(!o.status.success(), "{args:?}");
        let err = stderr(&o);
        assert!(
            err.contains(want) && !err.contains("panicked"),
            "{args:?}: {err}"
        );
    }
}

#[test]
fn bench_detect_world_refuses_bad_bands_and_the_reference_itself() {
    let dir = tempfile::tempdir().unwrap();
    let o = skyfollow(
        &[
            "bench",
            "detect",
            "--world",
            "tiny",
            "--detector",
            "ground-truth",
        ],
        dir.path(),
    );
    assert_refused(&o, &["reference itself"]);
    let o = skyfollow(
        &["bench", "detect", "--world", "tiny", "--bands", "8,4"],
        dir.path(),
    );
    assert_refused(&o, &["--bands", "increasing"]);
}
