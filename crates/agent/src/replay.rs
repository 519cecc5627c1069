//! Replay buffer storing each frame once as u8.
//!
//! A stacked observation of `k` frames is rebuilt by index, so one transition
//! costs about `H * W` bytes instead of `2 * k * H * W * 4`. Slots form a ring
//! of frames; a slot pushed by [`ReplayBuffer::push_reset`] starts an episode
//! and a slot pushed by [`ReplayBuffer::push_step`] ends a transition (it
//! holds the frame after the action, and the action, reward and flags). A
//! stack ending at a slot walks back at most `k - 1` slots but never past the
//! episode's first frame, which it repeats instead (as the Env's reset stack
//! does), so stacks never mix episodes.

use crate::AgentError;
use rand::Rng;
use safetensors::tensor::{Dtype, TensorView};
use std::collections::HashMap;
use std::io::Write;
use std::path::Path;

/// A sampled minibatch, ready for the network.
#[derive(Clone, Debug, Default)]
pub struct Batch {
    /// `[B, k, H, W]` observations as f32 in `[0, 1]`.
    pub obs: Vec<f32>,
    /// `[B, k, H, W]` next observations as f32 in `[0, 1]`.
    pub next_obs: Vec<f32>,
    pub actions: Vec<u32>,
    pub rewards: Vec<f32>,
    /// 1.0 where the episode ended by termination (no bootstrap).
    pub terminated: Vec<f32>,
    /// 1.0 where the episode was cut by the time limit (bootstraps).
    pub truncated: Vec<f32>,
    /// The teacher's action in `s` ([`NO_LABEL`] where none was recorded):
    /// the learner's imitation term (`agent.imitation_weight`) pulls the
    /// greedy action toward it.
    pub labels: Vec<u32>,
    /// Dense labels: `[B, A]` margins of the imitation term per action
    /// (`agent.imitation_cost_scale`), a row of NaN where the sample has
    /// none (the constant margin applies); empty when no sample in the
    /// buffer has any.
    pub margins: Vec<f32>,
}

/// The label of a transition no teacher labelled.
pub const NO_LABEL: u32 = u32::MAX;

impl Batch {
    pub fn len(&self) -> usize {
        self.actions.len()
    }
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }

    /// Replaces the samples `rows` by their mirror images: every frame of
    /// s and s' flipped left-right (rows of `width` pixels), the action,
    /// the label and the dense margins moved to the mirror twins `twin`
    /// (`twin[a]` is the action that mirrors `a`).
    pub fn mirror(&mut self, rows: &[usize], twin: &[u32], width: usize) {
        let n = self.len().max(1);
        let obs_len = self.obs.len() / n;
        let a = twin.len();
        let mut row = vec![0.0f32; a];
        for &i in rows {
            for buf in [&mut self.obs, &mut self.next_obs] {
                for line in buf[i * obs_len..(i + 1) * obs_len].chunks_exact_mut(width) {
                    line.reverse();
                }
            }
            self.actions[i] = twin[self.actions[i] as usize];
            if self.labels[i] != NO_LABEL {
                self.labels[i] = twin[self.labels[i] as usize];
            }
            if self.margins.len() == n * a {
                let m = &mut self.margins[i * a..(i + 1) * a];
                for (k, &v) in m.iter().enumerate() {
                    row[twin[k] as usize] = v;
                }
                m.copy_from_slice(&row);
            }
        }
    }
}

/// Ring buffer of u8 frames with per-slot transition data.
pub struct ReplayBuffer {
    frames_per_stack: usize,
    frame_len: usize,
    capacity: usize,
    frames: Vec<u8>,
    actions: Vec<u32>,
    rewards: Vec<f32>,
    /// The teacher's action per step slot, or [`NO_LABEL`].
    labels: Vec<u32>,
    /// Per-action margins per slot (`margin_width` each, NaN: none); empty
    /// until the first dense label.
    margins: Vec<f32>,
    margin_width: usize,
    /// bit 0: episode start, bit 1: terminated, bit 2: truncated.
    flags: Vec<u8>,
    /// Slots ever pushed; slot of absolute index `i` is `i % capacity`.
    total: u64,
}

const START: u8 = 1;
const TERMINATED: u8 = 2;
const TRUNCATED: u8 = 4;

/// u8 pixel to network input: `v / 255`.
const fn lut() -> [f32; 256] {
    let mut t = [0.0f32; 256];
    let mut i = 0;
    while i < 256 {
        t[i] = i as f32 / 255.0;
        i += 1;
    }
    t
}
static TO_F32: [f32; 256] = lut();

/// Converts u8 pixels to f32 in `[0, 1]`.
pub fn u8_to_unit(src: &[u8], dst: &mut [f32]) {
    for (d, s) in dst.iter_mut().zip(src) {
        *d = TO_F32[*s as usize];
    }
}

impl ReplayBuffer {
    /// An empty buffer for stacks of `frames_per_stack` frames of `frame_len`
    /// bytes, holding at most `capacity` frames.
    pub fn new(frames_per_stack: usize, frame_len: usize, capacity: usize) -> Self {
        Self {
            frames_per_stack,
            frame_len,
            capacity,
            frames: Vec::new(),
            actions: Vec::new(),
            rewards: Vec::new(),
            labels: Vec::new(),
            margins: Vec::new(),
            margin_width: 0,
            flags: Vec::new(),
            total: 0,
        }
    }

    /// Memory per stored transition: one frame plus action, label, reward,
    /// flags and (with dense labels) the margins.
    pub fn bytes_per_transition(&self) -> usize {
        let f32s = 1 + self.margin_width;
        self.frame_len + 2 * std::mem::size_of::<u32>() + f32s * std::mem::size_of::<f32>() + 1
    }

    /// Frames currently held.
    pub fn len(&self) -> usize {
        self.total.min(self.capacity as u64) as usize
    }
    pub fn is_empty(&self) -> bool {
        self.total == 0
    }

    fn check_frame(&self, frame: &[u8]) -> Result<(), AgentError> {
        if frame.len() != self.frame_len {
            return Err(AgentError::Shape(format!(
                "replay frame has {} bytes, expected {} (H*W)",
                frame.len(),
                self.frame_len
            )));
        }
        Ok(())
    }

    fn push(&mut self, frame: &[u8], action: u32, reward: f32, flags: u8) {
        let slot = (self.total % self.capacity as u64) as usize;
        if self.flags.len() < self.capacity {
            self.frames.extend_from_slice(frame);
            self.actions.push(action);
            self.rewards.push(reward);
            self.labels.push(NO_LABEL);
            self.margins
                .extend(std::iter::repeat_n(f32::NAN, self.margin_width));
            self.flags.push(flags);
        } else {
            self.frames[slot * self.frame_len..(slot + 1) * self.frame_len].copy_from_slice(frame);
            self.actions[slot] = action;
            self.rewards[slot] = reward;
            self.labels[slot] = NO_LABEL;
            self.margin_row(slot).fill(f32::NAN);
            self.flags[slot] = flags;
        }
        self.total += 1;
    }

    /// Starts an episode with its first frame.
    pub fn push_reset(&mut self, frame: &[u8]) -> Result<(), AgentError> {
        self.check_frame(frame)?;
        self.push(frame, 0, 0.0, START);
        Ok(())
    }

    /// Records one step: the action taken, its reward, the frame after it and
    /// how the episode ended (if it did).
    pub fn push_step(
        &mut self,
        action: u32,
        reward: f32,
        frame_after: &[u8],
        terminated: bool,
        truncated: bool,
    ) -> Result<(), AgentError> {
        self.check_frame(frame_after)?;
        if self.total == 0 {
            return Err(AgentError::Shape(
                "replay push_step before any push_reset".into(),
            ));
        }
        let f = if terminated { TERMINATED } else { 0 } | if truncated { TRUNCATED } else { 0 };
        self.push(frame_after, action, reward, f);
        Ok(())
    }

    /// Labels the newest transition with the teacher's action in its state
    /// `s` (call after [`Self::push_step`]).
    pub fn label_newest(&mut self, label: u32) -> Result<(), AgentError> {
        let newest = self.total.checked_sub(1).map(|t| self.slot(t));
        match newest {
            Some(s) if self.flags[s] & START == 0 => {
                self.labels[s] = label;
                Ok(())
            }
            _ => Err(AgentError::Shape(
                "replay label_newest: the newest slot is no step".into(),
            )),
        }
    }

    /// Labels the newest transition like [`Self::label_newest`], with the
    /// margin of each action (a dense label; all rows have its width).
    pub fn label_newest_dense(&mut self, label: u32, margins: &[f32]) -> Result<(), AgentError> {
        if self.margin_width == 0 {
            self.margin_width = margins.len();
            self.margins = vec![f32::NAN; self.flags.len() * margins.len()];
        }
        if margins.len() != self.margin_width || margins.iter().any(|m| !m.is_finite()) {
            return Err(AgentError::Shape(format!(
                "replay margins: {} values, expected {} finite ones",
                margins.len(),
                self.margin_width
            )));
        }
        self.label_newest(label)?;
        let slot = self.slot(self.total - 1);
        self.margin_row(slot).copy_from_slice(margins);
        Ok(())
    }

    fn margin_row(&mut self, slot: usize) -> &mut [f32] {
        let w = self.margin_width;
        &mut self.margins[slot * w..(slot + 1) * w]
    }

    fn slot(&self, abs: u64) -> usize {
        (abs % self.capacity as u64) as usize
    }

    fn oldest(&self) -> u64 {
        self.total - self.len() as u64
    }

    /// Absolute indices of the `k` frames of the stack ending at `end`, oldest first.
    fn stack_indices(&self, end: u64, out: &mut [u64]) {
        let k = self.frames_per_stack;
        let mut cur = end;
        out[k - 1] = cur;
        for i in (0..k - 1).rev() {
            if self.flags[self.slot(cur)] & START == 0 && cur > self.oldest() {
                cur -= 1;
            }
            out[i] = cur;
        }
    }

    /// Writes the stack ending at absolute index `end` as u8 `[k, H, W]`.
    pub fn stack_u8(&self, end: u64, out: &mut [u8]) {
        let mut idx = vec![0u64; self.frames_per_stack];
        self.stack_indices(end, &mut idx);
        for (i, a) in idx.iter().enumerate() {
            let s = self.slot(*a);
            out[i * self.frame_len..(i + 1) * self.frame_len]
                .copy_from_slice(&self.frames[s * self.frame_len..(s + 1) * self.frame_len]);
        }
    }

    fn stack_f32(&self, end: u64, idx: &mut [u64], out: &mut [f32]) {
        self.stack_indices(end, idx);
        for (i, a) in idx.iter().enumerate() {
            let s = self.slot(*a);
            u8_to_unit(
                &self.frames[s * self.frame_len..(s + 1) * self.frame_len],
                &mut out[i * self.frame_len..(i + 1) * self.frame_len],
            );
        }
    }

    /// Whether the transition ending at absolute index `t` is sampleable: a
    /// step slot whose previous frame and whole observation stack are still held.
    fn valid(&self, t: u64) -> bool {
        if t <= self.oldest() || t >= self.total || self.flags[self.slot(t)] & START != 0 {
            return false;
        }
        // The observation stack ends at t-1; it must not reach back past the
        // oldest held frame unless it meets its episode start first.
        let mut cur = t - 1;
        for _ in 0..self.frames_per_stack - 1 {
            if self.flags[self.slot(cur)] & START != 0 {
                return true;
            }
            if cur == self.oldest() {
                return false;
            }
            cur -= 1;
        }
        true
    }

    /// Whether at least one transition can be sampled. Looks only at the
    /// newest slots: the newest step slot is valid unless the buffer is tiny.
    pub fn can_sample(&self) -> bool {
        let window = 4 * self.frames_per_stack as u64 + 4;
        let lo = (self.oldest() + 1).max(self.total.saturating_sub(window));
        (lo..self.total).any(|t| self.valid(t))
    }

    /// Samples `batch` transitions uniformly (with replacement) using `rng`.
    pub fn sample(&self, batch: usize, rng: &mut impl Rng) -> Result<Batch, AgentError> {
        let mut out = Batch::default();
        self.sample_into(batch, rng, &mut out)?;
        Ok(out)
    }

    /// Like [`Self::sample`], reusing `out`'s allocations.
    pub fn sample_into(
        &self,
        batch: usize,
        rng: &mut impl Rng,
        out: &mut Batch,
    ) -> Result<(), AgentError> {
        if !self.can_sample() {
            return Err(AgentError::Shape(
                "replay buffer holds no complete transition yet".into(),
            ));
        }
        let obs_len = self.frames_per_stack * self.frame_len;
        out.obs.resize(batch * obs_len, 0.0);
        out.next_obs.resize(batch * obs_len, 0.0);
        out.actions.clear();
        out.rewards.clear();
        out.terminated.clear();
        out.truncated.clear();
        out.labels.clear();
        out.margins.clear();
        let mut idx = vec![0u64; self.frames_per_stack];
        for i in 0..batch {
            let t = loop {
                let t = rng.gen_range(self.oldest() + 1..self.total);
                if self.valid(t) {
                    break t;
                }
            };
            let s = self.slot(t);
            self.stack_f32(
                t - 1,
                &mut idx,
                &mut out.obs[i * obs_len..(i + 1) * obs_len],
            );
            self.stack_f32(
                t,
                &mut idx,
                &mut out.next_obs[i * obs_len..(i + 1) * obs_len],
            );
            out.actions.push(self.actions[s]);
            out.rewards.push(self.rewards[s]);
            out.labels.push(self.labels[s]);
            let w = self.margin_width;
            out.margins
                .extend_from_slice(&self.margins[s * w..(s + 1) * w]);
            out.terminated.push(if self.flags[s] & TERMINATED != 0 {
                1.0
            } else {
                0.0
            });
            out.truncated.push(if self.flags[s] & TRUNCATED != 0 {
                1.0
            } else {
                0.0
            });
        }
        Ok(())
    }

    /// The largest stored action or label, if any (a loaded buffer's are
    /// checked against the agent's action count).
    pub fn max_action(&self) -> Option<u32> {
        let labels = self.labels.iter().copied().filter(|&l| l != NO_LABEL);
        self.actions.iter().copied().chain(labels).max()
    }

    /// Saves the whole buffer (frames, transition data, position) to a safetensors file.
    pub fn save(&self, path: &Path) -> Result<(), AgentError> {
        let n = self.flags.len();
        let total = self.total.to_le_bytes();
        let actions: Vec<u8> = self.actions.iter().flat_map(|a| a.to_le_bytes()).collect();
        let rewards: Vec<u8> = self.rewards.iter().flat_map(|a| a.to_le_bytes()).collect();
        let labels: Vec<u8> = self.labels.iter().flat_map(|a| a.to_le_bytes()).collect();
        let margins: Vec<u8> = self.margins.iter().flat_map(|a| a.to_le_bytes()).collect();
        let mut tensors = vec![
            (
                "frames",
                TensorView::new(Dtype::U8, vec![n, self.frame_len], &self.frames)?,
            ),
            ("actions", TensorView::new(Dtype::U32, vec![n], &actions)?),
            ("rewards", TensorView::new(Dtype::F32, vec![n], &rewards)?),
            ("labels", TensorView::new(Dtype::U32, vec![n], &labels)?),
            ("flags", TensorView::new(Dtype::U8, vec![n], &self.flags)?),
            ("total", TensorView::new(Dtype::U64, vec![1], &total)?),
        ];
        if self.margin_width > 0 {
            let shape = vec![n, self.margin_width];
            tensors.push(("margins", TensorView::new(Dtype::F32, shape, &margins)?));
        }
        let meta: HashMap<String, String> = [
            ("format".to_string(), "skyfollow-replay".to_string()),
            (
                "frames_per_stack".to_string(),
                self.frames_per_stack.to_string(),
            ),
            ("frame_len".to_string(), self.frame_len.to_string()),
            ("capacity".to_string(), self.capacity.to_string()),
        ]
        .into();
        crate::io::write_atomic(path, |w| {
            let bytes =
                crate::io::deterministic_header(safetensors::serialize(tensors, Some(meta))?);
            w.write_all(&bytes)?;
            Ok(())
        })
    }

    /// Loads a buffer saved by [`Self::save`]; its geometry must match this one's.
    pub fn load(&mut self, path: &Path) -> Result<(), AgentError> {
        let bytes = std::fs::read(path).map_err(|e| AgentError::io(path, e))?;
        self.load_bytes(&bytes, &path.display().to_string())
    }

    /// [`Self::load`] from a replay file's bytes; `origin` names it in errors.
    pub fn load_bytes(&mut self, bytes: &[u8], origin: &str) -> Result<(), AgentError> {
        let (_, header) = safetensors::SafeTensors::read_metadata(bytes)?;
        let meta = header.metadata().clone().unwrap_or_default();
        let want = [
            ("frames_per_stack", self.frames_per_stack),
            ("frame_len", self.frame_len),
            ("capacity", self.capacity),
        ];
        for (k, v) in want {
            let got = meta.get(k).map(String::as_str).unwrap_or("missing");
            if got != v.to_string() {
                return Err(AgentError::Format(format!(
                    "{origin}: replay {k} is {got}, expected {v}"
                )));
            }
        }
        let st = safetensors::SafeTensors::deserialize(bytes)?;
        let get = |name: &str| {
            st.tensor(name)
                .map(|t| t.data().to_vec())
                .map_err(|e| AgentError::Format(format!("{origin}: {name}: {e}")))
        };
        let frames = get("frames")?;
        let actions: Vec<u32> = get("actions")?
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes(c.try_into().unwrap()))
            .collect();
        let rewards: Vec<f32> = get("rewards")?
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect();
        let flags = get("flags")?;
        // Files from before labels existed hold none.
        let labels: Vec<u32> = match st.tensor("labels") {
            Ok(t) => t
                .data()
                .chunks_exact(4)
                .map(|c| u32::from_le_bytes(c.try_into().unwrap()))
                .collect(),
            Err(_) => vec![NO_LABEL; flags.len()],
        };
        // Files without dense labels hold no margins.
        let (margins, margin_width): (Vec<f32>, usize) = match st.tensor("margins") {
            Ok(t) if t.shape().len() == 2 && t.shape()[0] == flags.len() => (
                t.data()
                    .chunks_exact(4)
                    .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
                    .collect(),
                t.shape()[1],
            ),
            Ok(t) => {
                return Err(AgentError::Format(format!(
                    "{origin}: replay margins of shape {:?}, expected [{}, actions]",
                    t.shape(),
                    flags.len()
                )))
            }
            Err(_) => (Vec::new(), 0),
        };
        let total = u64::from_le_bytes(
            get("total")?
                .try_into()
                .map_err(|_| AgentError::Format(format!("{origin}: bad total")))?,
        );
        let n = flags.len();
        if frames.len() != n * self.frame_len
            || actions.len() != n
            || rewards.len() != n
            || labels.len() != n
            || n > self.capacity
            || total < n as u64
            // Until it wraps the buffer holds every frame ever pushed; a
            // larger count would make sampling read past the frames held.
            || (n < self.capacity && total != n as u64)
        {
            return Err(AgentError::Format(format!(
                "{origin}: inconsistent replay tensors"
            )));
        }
        self.frames = frames;
        self.actions = actions;
        self.rewards = rewards;
        self.labels = labels;
        self.margins = margins;
        self.margin_width = margin_width;
        self.flags = flags;
        self.total = total;
        Ok(())
    }
}
