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

/// `rayon::join`, run in place on a one-thread pool. Called from outside
/// the pool (the env loop's `act`, a one-thread training run), rayon hands
/// both halves to its worker and parks the caller on a futex, a thread
/// switch each way for no parallelism; the halves write disjoint outputs,
/// so the order does not change a bit of the result.
pub fn join<A, B, RA, RB>(a: A, b: B) -> (RA, RB)
where
    A: FnOnce() -> RA + Send,
    B: FnOnce() -> RB + Send,
    RA: Send,
    RB: Send,
{
    if rayon::current_num_threads() == 1 {
        (a(), b())
    } else {
        rayon::join(a, b)
    }
}
