//! Finding the real model and photographs that model-backed tests use (this
//! crate's and the CLI's), which `scripts/fetch-test-assets.sh` fetches.
//!
//! A missing file makes a test skip with a printed reason, unless
//! `SKYFOLLOW_REQUIRE_MODELS=1` (as CI sets it), which makes it fail.

use std::path::{Path, PathBuf};

use crate::models;

/// Set to `1` to make missing test assets a failure instead of a skip.
pub const REQUIRE_ENV: &str = "SKYFOLLOW_REQUIRE_MODELS";
/// Directory of the test photographs [default: `test-assets` in the workspace].
pub const ASSETS_ENV: &str = "SKYFOLLOW_TEST_ASSETS";

/// The workspace root (two levels above this crate).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// `path` if it exists; otherwise prints why the calling test skips and
/// returns `None`, or panics when [`REQUIRE_ENV`] is `1`.
pub fn present(path: PathBuf) -> Option<PathBuf> {
    if path.is_file() {
        return Some(path);
    }
    let msg = format!(
        "{} is missing; run scripts/fetch-test-assets.sh",
        path.display()
    );
    if std::env::var(REQUIRE_ENV).as_deref() == Ok("1") {
        panic!("{REQUIRE_ENV}=1 but {msg}");
    }
    eprintln!("skipping: {msg}");
    None
}

/// The engine this build's model-backed tests run (tract when built, else
/// onnxruntime), the model file it reads and the config that selects it;
/// `None` (skipped, or a failure under [`REQUIRE_ENV`]) when the file, or
/// for onnxruntime the library `ORT_DYLIB_PATH` names, is missing.
pub fn ssdlite_setup() -> Option<(PathBuf, crate::SsdliteConfig)> {
    use crate::engine::EngineKind;
    let engine = EngineKind::built();
    let pb = models::model_path(&models::SSDLITE, None);
    let path = present(pb.with_file_name(engine.file_name()))?;
    if engine == EngineKind::Onnxruntime {
        let lib = std::env::var_os("ORT_DYLIB_PATH").map(PathBuf::from);
        present(lib.unwrap_or_else(|| PathBuf::from("$ORT_DYLIB_PATH (unset)")))?;
    }
    let config = crate::SsdliteConfig {
        engine,
        ..Default::default()
    };
    Some((path, config))
}

/// A test photograph (`astronaut.png`, `coffee.png`).
pub fn photo(name: &str) -> Option<PathBuf> {
    let dir = std::env::var_os(ASSETS_ENV)
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace_root().join("test-assets"));
    present(dir.join(name))
}
