//! How far an update is from the machine's limit: the D3QN update's FLOP
//! count from the network's shapes, and the CPU's peak for the arithmetic
//! path the learner ran, so `bench train` prints the distance instead of
//! leaving it to be guessed.
//!
//! The count is of the useful multiply-adds (two FLOP each) of what
//! [`crate::bench`] times: the online network forward on s and on s', the
//! target network forward on s', and the backward of the online pass on s
//! (weight gradients of every layer, input gradients of every layer but the
//! first, whose input is the observation). Biases, ReLUs, the loss and Adam
//! are left out (well under 1% here).
//!
//! The peak is per core: AMX-BF16 1024 FLOP a cycle (a 16x32 by 32x16 tile
//! product, 8192 multiply-adds, every 16 cycles), AVX-512 64 (two 16-lane
//! FMA ports), AVX2 32 (two 8-lane FMA ports, as on Zen 3 and Intel since
//! Haswell), times the clock the kernel reports. A CPU whose FMA ports are
//! fewer (one AVX-512 port on some Xeons) reaches half of the AVX-512 figure.

use crate::qnet::{conv_out, ObsShape, CONV_LAYERS, HIDDEN};
use serde::Serialize;

/// Multiply-adds of one forward pass of one observation, split into the
/// first convolution (whose input gradient the backward skips) and the rest.
pub fn forward_macs(shape: ObsShape, n_actions: usize) -> (u64, u64) {
    let (mut h, mut w, mut c) = (shape.height, shape.width, shape.frames);
    let mut layers = Vec::new();
    for (o, k, s) in CONV_LAYERS {
        h = conv_out(h, k, s);
        w = conv_out(w, k, s);
        layers.push((h * w * o * c * k * k) as u64);
        c = o;
    }
    let flat = (c * h * w) as u64;
    let streams: u64 = [1, n_actions as u64]
        .iter()
        .map(|&out| flat * HIDDEN as u64 + HIDDEN as u64 * out)
        .sum();
    (layers[0], layers[1..].iter().sum::<u64>() + streams)
}

/// FLOP of one update of a batch of `batch` transitions (see the module).
pub fn update_flops(shape: ObsShape, n_actions: usize, batch: usize) -> u64 {
    let (first, rest) = forward_macs(shape, n_actions);
    let fwd = first + rest;
    // 3 forwards (online s, online s', target s'), backward: weights (fwd)
    // and inputs (all but the first layer).
    2 * batch as u64 * (3 * fwd + fwd + rest)
}

/// The arithmetic a learner's products ran on, and its peak.
#[derive(Clone, Debug, Serialize)]
pub struct Peak {
    /// `amx-bf16`, `avx512-fma`, `avx2-fma` or `scalar`.
    pub path: &'static str,
    /// FLOP per cycle per core of that path.
    pub flop_per_cycle: u32,
    /// The clock used (GHz) and where it was read.
    pub clock_ghz: f64,
    pub clock_source: &'static str,
    /// Peak GFLOP/s of `threads` cores.
    pub gflops: f64,
}

/// The peak of `threads` cores for a learner backend (`fused-bf16-amx`
/// runs on AMX; the others on the widest FMA the CPU has).
pub fn peak(backend: &str, threads: usize) -> Peak {
    let (path, flop_per_cycle) = if backend.contains("amx") {
        ("amx-bf16", 1024)
    } else {
        simd_path()
    };
    let (clock_ghz, clock_source) = clock_ghz();
    Peak {
        path,
        flop_per_cycle,
        clock_ghz,
        clock_source,
        gflops: flop_per_cycle as f64 * clock_ghz * threads as f64,
    }
}

#[cfg(target_arch = "x86_64")]
fn simd_path() -> (&'static str, u32) {
    if is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("fma") {
        ("avx512-fma", 64)
    } else if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
        ("avx2-fma", 32)
    } else {
        ("scalar", 2)
    }
}

#[cfg(not(target_arch = "x86_64"))]
fn simd_path() -> (&'static str, u32) {
    // aarch64's NEON: two 4-lane FMA pipes on most cores.
    ("neon-fma", 16)
}

/// The nominal clock: cpufreq's maximum where the kernel has it, else the
/// first `cpu MHz` of /proc/cpuinfo (a virtual machine's host clock), else
/// 2.0 GHz (said so in the source).
fn clock_ghz() -> (f64, &'static str) {
    let max = std::fs::read_to_string("/sys/devices/system/cpu/cpu0/cpufreq/cpuinfo_max_freq")
        .ok()
        .and_then(|s| s.trim().parse::<f64>().ok());
    if let Some(khz) = max {
        return (khz / 1e6, "cpufreq max");
    }
    let mhz = std::fs::read_to_string("/proc/cpuinfo").ok().and_then(|s| {
        s.lines()
            .find(|l| l.starts_with("cpu MHz"))
            .and_then(|l| l.split(':').nth(1))
            .and_then(|v| v.trim().parse::<f64>().ok())
    });
    match mhz {
        Some(m) => (m / 1e3, "/proc/cpuinfo"),
        None => (2.0, "assumed"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Nature-DQN at 84x84x4 with 8 actions: the trunk's multiply-adds are
    /// the textbook 20x20x32x4x64 + 9x9x64x32x16 + 7x7x64x64x9, each
    /// 512-wide stream 3136x512 plus its head.
    #[test]
    fn the_count_matches_the_network_by_hand() {
        let shape = ObsShape {
            frames: 4,
            height: 84,
            width: 84,
        };
        let (first, rest) = forward_macs(shape, 8);
        assert_eq!(first, 20 * 20 * 32 * 4 * 64);
        let trunk = 9 * 9 * 64 * 32 * 16 + 7 * 7 * 64 * 64 * 9;
        let streams = 3136 * 512 + 512 + 3136 * 512 + 512 * 8;
        assert_eq!(rest, trunk + streams);
        // 5 forward-sized products less the first layer's input gradient.
        assert_eq!(
            update_flops(shape, 8, 32),
            2 * 32 * (5 * (first + rest) - first)
        );
    }

    #[test]
    fn the_peak_scales_with_the_threads() {
        let one = peak("fused", 1);
        let two = peak("fused", 2);
        assert!((two.gflops - 2.0 * one.gflops).abs() < 1e-9);
        assert_eq!(peak("fused-bf16-amx", 1).path, "amx-bf16");
    }
}
