use crate::replay::{ReplayBuffer, NO_LABEL};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A 1-pixel frame whose value encodes (episode, step), so a stack shows
/// exactly which frames it was built from.
fn px(ep: u8, t: u8) -> [u8; 1] {
    [ep * 50 + t]
}

/// The frame bytes a sampled (normalised) observation was built from.
fn bytes(obs: &[f32]) -> Vec<u8> {
    obs.iter().map(|v| (v * 255.0).round() as u8).collect()
}

/// Where `buf` is saved in `dir` (as `replay.safetensors`).
fn saved(buf: &ReplayBuffer, dir: &tempfile::TempDir) -> std::path::PathBuf {
    let path = dir.path().join("replay.safetensors");
    buf.save(&path).unwrap();
    path
}

fn fill(buf: &mut ReplayBuffer, episodes: &[usize]) {
    for (ep, len) in episodes.iter().enumerate() {
        buf.push_reset(&px(ep as u8, 0)).unwrap();
        for t in 1..=*len {
            let last = t == *len;
            buf.push_step(
                t as u32 % 3,
                t as f32,
                &px(ep as u8, t as u8),
                last && ep % 2 == 0,
                last && ep % 2 == 1,
            )
            .unwrap();
        }
    }
}

#[test]
fn stacks_repeat_the_first_frame_and_never_mix_episodes() {
    let mut buf = ReplayBuffer::new(4, 1, 1000);
    fill(&mut buf, &[5, 2, 6]);
    let mut out = [0u8; 4];
    // Absolute indices: episode 0 at 0..=5, episode 1 at 6..=8, episode 2 at 9..=15.
    for (index, want, why) in [
        (0, [0, 0, 0, 0], "reset stack = k copies of the first frame"),
        (2, [0, 0, 1, 2], "within episode 0"),
        (5, [2, 3, 4, 5], "within episode 0"),
        (7, [50, 50, 50, 51], "episode 1 never reaches episode 0"),
        (10, [100, 100, 100, 101], "within episode 2"),
    ] {
        buf.stack_u8(index, &mut out);
        assert_eq!(out, want, "stack at {index}: {why}");
    }
}

#[test]
fn sampled_transitions_stay_inside_one_episode() {
    let mut buf = ReplayBuffer::new(3, 1, 1000);
    fill(&mut buf, &[4, 1, 7, 3]);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let b = buf.sample(200, &mut rng).unwrap();
    for i in 0..200 {
        let obs = bytes(&b.obs[i * 3..i * 3 + 3]);
        let next = bytes(&b.next_obs[i * 3..i * 3 + 3]);
        let ep = next[2] / 50;
        assert!(
            obs.iter().chain(&next).all(|v| v / 50 == ep),
            "mixed episodes: {obs:?} -> {next:?}"
        );
        // next_obs is obs shifted by one step.
        assert_eq!(next[2], obs[2] + 1);
        assert_eq!(b.rewards[i], (next[2] % 50) as f32);
        assert_eq!(b.actions[i], (next[2] % 50) as u32 % 3);
        let len = [4u8, 1, 7, 3][ep as usize];
        let last = next[2] % 50 == len;
        assert_eq!(b.terminated[i], (last && ep.is_multiple_of(2)) as u8 as f32);
        assert_eq!(b.truncated[i], (last && ep % 2 == 1) as u8 as f32);
    }
}

#[test]
fn wrapped_ring_never_builds_stacks_from_overwritten_frames() {
    let mut buf = ReplayBuffer::new(4, 1, 10);
    fill(&mut buf, &[30]); // one long episode: only steps 21..=30 remain
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let b = buf.sample(100, &mut rng).unwrap();
    for i in 0..100 {
        let obs = bytes(&b.obs[i * 4..i * 4 + 4]);
        assert!(
            obs.windows(2).all(|w| w[1] == w[0] + 1),
            "stack not consecutive: {obs:?}"
        );
        assert!(obs[0] >= 21);
    }
    assert_eq!(buf.len(), 10);
}

#[test]
fn sampling_is_seeded_and_save_load_round_trips() {
    let mut buf = ReplayBuffer::new(2, 6, 50);
    for ep in 0..5u8 {
        buf.push_reset(&[ep; 6]).unwrap();
        for t in 0..12u8 {
            buf.push_step(t as u32, t as f32 * 0.5, &[ep * 20 + t; 6], t == 11, false)
                .unwrap();
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let path = saved(&buf, &dir);
    let mut back = ReplayBuffer::new(2, 6, 50);
    back.load(&path).unwrap();
    let a = buf.sample(16, &mut ChaCha8Rng::seed_from_u64(9)).unwrap();
    let b = back.sample(16, &mut ChaCha8Rng::seed_from_u64(9)).unwrap();
    assert_eq!(
        (a.obs, a.next_obs, a.actions, a.rewards, a.terminated),
        (b.obs, b.next_obs, b.actions, b.rewards, b.terminated)
    );
    assert!(a.labels.iter().all(|&l| l == NO_LABEL));
    let mut wrong = ReplayBuffer::new(2, 6, 40);
    let err = wrong.load(&path).unwrap_err().to_string();
    assert!(err.contains("capacity is 50, expected 40"), "{err}");
}

#[test]
fn bad_frames_are_rejected_with_sizes_named() {
    let mut buf = ReplayBuffer::new(4, 84 * 84, 10);
    let err = buf.push_reset(&[0u8; 10]).unwrap_err().to_string();
    assert!(err.contains("10 bytes, expected 7056"), "{err}");
    assert!(
        buf.push_step(0, 0.0, &[0u8; 7056], false, false).is_err(),
        "step before reset"
    );
    assert_eq!(buf.bytes_per_transition(), 7056 + 13);
}

#[test]
fn a_saved_position_past_the_frames_held_is_refused() {
    // 5 frames of a 50-frame buffer, with `total` rewritten to 1000: the
    // buffer would think itself full and sample slots it never held.
    let mut buf = ReplayBuffer::new(2, 6, 50);
    buf.push_reset(&[1; 6]).unwrap();
    for t in 0..4u8 {
        buf.push_step(0, 0.0, &[t; 6], false, false).unwrap();
    }
    let dir = tempfile::tempdir().unwrap();
    let path = saved(&buf, &dir);
    let bytes = std::fs::read(&path).unwrap();
    let (_, header) = safetensors::SafeTensors::read_metadata(&bytes).unwrap();
    let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let total = 1000u64.to_le_bytes();
    let views: Vec<(String, safetensors::tensor::TensorView)> = st
        .tensors()
        .into_iter()
        .map(|(name, v)| {
            let data = if name == "total" {
                &total[..]
            } else {
                v.data()
            };
            let view =
                safetensors::tensor::TensorView::new(v.dtype(), v.shape().to_vec(), data).unwrap();
            (name, view)
        })
        .collect();
    let patched = safetensors::serialize(views, header.metadata().clone()).unwrap();
    let mut back = ReplayBuffer::new(2, 6, 50);
    let err = back
        .load_bytes(&patched, "r.safetensors")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("r.safetensors: inconsistent replay tensors"),
        "{err}"
    );
}

/// A label set on the newest step is sampled with that transition, survives
/// save and load, and is cleared when its slot is overwritten; a file from
/// before labels existed loads with none.
#[test]
fn labels_follow_their_transition_through_save_and_wrap() {
    let mut buf = ReplayBuffer::new(1, 1, 6);
    assert!(buf.label_newest(1).is_err(), "nothing pushed");
    buf.push_reset(&[0]).unwrap();
    assert!(buf.label_newest(1).is_err(), "newest is an episode start");
    for t in 1..=4u8 {
        buf.push_step(0, 0.0, &[t], false, false).unwrap();
        if t.is_multiple_of(2) {
            buf.label_newest(t as u32 + 10).unwrap();
        }
    }
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let b = buf.sample(64, &mut rng).unwrap();
    for (next, label) in b.next_obs.iter().zip(&b.labels) {
        let t = (next * 255.0).round() as u32;
        let want = if t.is_multiple_of(2) {
            t + 10
        } else {
            NO_LABEL
        };
        assert_eq!(*label, want, "transition into frame {t}");
    }
    assert_eq!(buf.max_action(), Some(14));

    let dir = tempfile::tempdir().unwrap();
    let path = saved(&buf, &dir);
    let mut back = ReplayBuffer::new(1, 1, 6);
    back.load(&path).unwrap();
    let c = back.sample(64, &mut ChaCha8Rng::seed_from_u64(3)).unwrap();
    assert_eq!((&b.next_obs, &b.labels), (&c.next_obs, &c.labels));

    // Without the labels tensor (an older file): no labels.
    let bytes = std::fs::read(&path).unwrap();
    let (_, header) = safetensors::SafeTensors::read_metadata(&bytes).unwrap();
    let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let views: Vec<_> = st
        .tensors()
        .into_iter()
        .filter(|(n, _)| n != "labels")
        .collect();
    let old = safetensors::serialize(views, header.metadata().clone()).unwrap();
    let mut back = ReplayBuffer::new(1, 1, 6);
    back.load_bytes(&old, "old.safetensors").unwrap();
    let c = back.sample(16, &mut rng).unwrap();
    assert!(c.labels.iter().all(|&l| l == NO_LABEL));

    // Overwriting the labelled slots clears their labels.
    for t in 5..=12u8 {
        buf.push_step(0, 0.0, &[t], false, false).unwrap();
    }
    let d = buf.sample(64, &mut rng).unwrap();
    assert!(d.labels.iter().all(|&l| l == NO_LABEL), "{:?}", d.labels);
}

/// Dense labels: each transition's margins are sampled with it (a row of
/// NaN where a step has none, including steps pushed before the first
/// dense label), survive save and load, and are cleared on overwrite; a
/// row of the wrong width or with a NaN is refused.
#[test]
fn dense_margins_follow_their_transition_through_save_and_wrap() {
    let mut buf = ReplayBuffer::new(1, 1, 6);
    buf.push_reset(&[0]).unwrap();
    for t in 1..=4u8 {
        buf.push_step(0, 0.0, &[t], false, false).unwrap();
        if t >= 2 {
            let m = t as f32 / 10.0;
            buf.label_newest_dense(0, &[0.0, m, 2.0 * m]).unwrap();
        }
    }
    let e = buf
        .label_newest_dense(0, &[0.0, 1.0])
        .unwrap_err()
        .to_string();
    assert!(e.contains("2 values, expected 3"), "{e}");
    assert!(buf.label_newest_dense(0, &[0.0, f32::NAN, 1.0]).is_err());
    assert_eq!(buf.bytes_per_transition(), 1 + 8 + 4 * 4 + 1);
    let check = |b: &crate::replay::Batch| {
        for (i, next) in b.next_obs.iter().enumerate() {
            let t = (next * 255.0).round() as u8;
            let row = &b.margins[3 * i..3 * i + 3];
            if t >= 2 {
                let m = t as f32 / 10.0;
                assert_eq!(row, [0.0, m, 2.0 * m], "transition into frame {t}");
            } else {
                assert!(row.iter().all(|v| v.is_nan()), "frame {t}: {row:?}");
            }
        }
    };
    let b = buf.sample(64, &mut ChaCha8Rng::seed_from_u64(4)).unwrap();
    check(&b);
    let dir = tempfile::tempdir().unwrap();
    let path = saved(&buf, &dir);
    let mut back = ReplayBuffer::new(1, 1, 6);
    back.load(&path).unwrap();
    check(&back.sample(64, &mut ChaCha8Rng::seed_from_u64(4)).unwrap());
    for t in 5..=12u8 {
        buf.push_step(0, 0.0, &[t], false, false).unwrap();
    }
    let d = buf.sample(64, &mut ChaCha8Rng::seed_from_u64(5)).unwrap();
    assert!(d.margins.iter().all(|v| v.is_nan()));
}

/// A mirrored sample has its frames' rows reversed and its action, label
/// and margins on the twins; the other samples stay; twice is the identity.
#[test]
fn mirroring_flips_the_frames_and_swaps_the_twins() {
    use crate::replay::Batch;
    // Two samples of one 2-frame 2x3 observation each; 3 actions, 0 <-> 2.
    let obs: Vec<f32> = (0..24).map(|v| v as f32).collect();
    let mut b = Batch {
        obs: obs.clone(),
        next_obs: obs.iter().map(|v| v + 100.0).collect(),
        actions: vec![0, 1],
        rewards: vec![0.0; 2],
        terminated: vec![0.0; 2],
        truncated: vec![0.0; 2],
        labels: vec![2, NO_LABEL],
        margins: vec![0.0, 0.5, 0.8, f32::NAN, f32::NAN, f32::NAN],
    };
    let twin = [2, 1, 0];
    let orig = b.clone();
    b.mirror(&[0], &twin, 3);
    assert_eq!(&b.obs[..6], &[2.0, 1.0, 0.0, 5.0, 4.0, 3.0]);
    assert_eq!(
        &b.next_obs[6..12],
        &[108.0, 107.0, 106.0, 111.0, 110.0, 109.0]
    );
    assert_eq!(&b.obs[12..], &orig.obs[12..], "sample 1 is not mirrored");
    assert_eq!(b.actions, vec![2, 1]);
    assert_eq!(b.labels, vec![0, NO_LABEL]);
    assert_eq!(&b.margins[..3], &[0.8, 0.5, 0.0]);
    b.mirror(&[0], &twin, 3);
    assert_eq!(b.obs, orig.obs);
    assert_eq!(b.next_obs, orig.next_obs);
    assert_eq!(
        (b.actions.clone(), b.labels.clone()),
        (orig.actions, orig.labels)
    );
    assert_eq!(&b.margins[..3], &orig.margins[..3]);
}
