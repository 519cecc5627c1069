//! A trained policy in formats other runtimes read.
//!
//! - [`onnx`]: the D3QN of a policy file as an ONNX model with its action
//!   table and observation shape in the metadata (`skyfollow export onnx`;
//!   docs/deploy.md). The protobuf messages are derived by hand with prost
//!   (`onnx::proto`), so the build needs no `protoc`.
//! - [`npy`]: `.npy` arrays, the exchange format of the check that holds an
//!   ONNX runtime's Q-values to skyfollow's own (`skyfollow export
//!   q-values`, `export observations`, `tests/onnx/`).
//!
//! Kept out of `skyfollow-agent` so that the learner carries no
//! deployment format; it reads policy files through
//! `skyfollow_agent::Policy::tensors_of`.

pub mod npy;
pub mod onnx;

pub use onnx::{policy_to_onnx, write_model, ExportError};
