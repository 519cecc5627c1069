//! The fused CPU learner: the whole D3QN update (online forward on s and s',
//! target forward on s', Huber loss, backward, clip and Adam) on flat f32
//! buffers, without candle's graph.
//!
//! - [`gemm`]: the one matrix-multiply seam, split in two fixed halves;
//! - [`amx`]: its bf16 products on AMX tiles (`agent.precision = "bf16"`,
//!   the default where the CPU has AMX-BF16);
//! - [`conv`]: im2col/col2im on `[C, B, H, W]` activations, and the im2col
//!   offsets through which the bf16 path gathers its operands;
//! - [`layout`]: where each parameter sits in the flat buffers;
//! - [`net`]: the dueling network's forward and backward;
//! - [`update`]: the learner (double-DQN targets, loss, Adam, target updates).
//!
//! candle's [`crate::QNetwork`] stays the reference; the tests hold this one
//! to it.

#[cfg(target_arch = "x86_64")]
pub mod amx;
#[cfg(not(target_arch = "x86_64"))]
#[path = "amx_stub.rs"]
pub mod amx;
pub mod conv;
pub mod gemm;
pub mod layout;
pub mod net;
pub mod update;

pub use gemm::Prec;
pub use layout::NetLayout;
pub use update::{Actor, FusedLearner, UpdateParams};
