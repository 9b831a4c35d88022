//! The replay buffer: every frame stored once, stacks rebuilt when sampled.
//!
//! The agent sees observations stacked by the framework's `FrameStack(k)` wrapper: `[k, ...]`,
//! oldest frame first. Consecutive observations of an episode share `k − 1` frames, so the buffer
//! keeps one ring of *frames* and one ring of *transitions*:
//!
//! - an episode adds its first frame at [`ReplayBuffer::begin_episode`] and one frame (the newest
//!   frame of `next_obs`) per [`ReplayBuffer::push`], so an episode of `L` steps stores `L + 1`
//!   frames;
//! - a transition stores the absolute index of the newest frame of its `obs` and its position in
//!   the episode; the stack of `obs` is the `k` frames ending there, except that a stack never
//!   reaches back before the episode's first frame — it repeats that frame instead, exactly as
//!   `FrameStack` pads at reset — and `next_obs` is the same stack one frame later;
//! - `terminated` and `truncated` are kept apart: only `terminated` stops bootstrapping;
//! - the frame ring holds `capacity + capacity/25 + k + 1` frames. When a new frame overwrites one
//!   that the oldest transitions still need, those transitions are dropped, so with very short
//!   episodes the buffer holds somewhat fewer than `capacity` transitions, and memory stays bounded:
//!   for 96×96 grayscale stacks, `1.04 × N × 9216` frame bytes plus 25 bytes per transition, below
//!   `1.05 × N × 9216`.
//!
//! Vector observations that are not stacks are the case `k = 1`: each observation is stored once
//! (the next observation of a transition is the observation of the one after it).
//!
//! All storage is allocated once, at its final size, when the buffer is created (the pages are
//! only touched as frames arrive); a buffer larger than the memory available is refused first,
//! with the capacity that fits.
//!
//! Saved (`replay.bin`, [`ReplayBuffer::save`]), the buffer is a little-endian header, the
//! storage, and a CRC-32 of everything before it. [`ReplayBuffer::load`] checks the checksum, that
//! the file's size is the one its header describes, and every index a sample could follow
//! (frames of live transitions still in the ring, actions below the agent's action count) before
//! the buffer is used, and names the file in every error.
//! It is not a safetensors file: `SafeTensors::deserialize` parses one slice holding the whole
//! file, so a load would hold the file and the ring at once (about 1 GB each for 96×96 byte frames
//! at the default capacity), where [`ReplayBuffer::load`] reads byte frames straight into the ring.

use rand::Rng;
use rlrt_core::anyhow::{self, Context};
use rlrt_core::{Obs, Result};
use std::io::{Read, Write};
use std::path::Path;

/// Extra frame slots, as a fraction `1/FRAME_HEADROOM` of the transition capacity, for the one
/// extra frame every episode stores.
const FRAME_HEADROOM: usize = 25;

/// Bytes of per-transition bookkeeping (frame index, position, action, two rewards, flags).
pub const TRANSITION_BYTES: usize = 8 + 4 + 4 + 4 + 4 + 1;

const TERMINATED: u8 = 1;
const TRUNCATED: u8 = 2;

/// Frame storage: bytes (pixels) or floats (vectors, latents).
#[derive(Debug, Clone, PartialEq)]
enum Frames {
    U8(Vec<u8>),
    F32(Vec<f32>),
}

impl Frames {
    fn len(&self) -> usize {
        match self {
            Frames::U8(v) => v.len(),
            Frames::F32(v) => v.len(),
        }
    }

    fn element_bytes(&self) -> usize {
        match self {
            Frames::U8(_) => 1,
            Frames::F32(_) => 4,
        }
    }
}

/// One frame to store: a borrowed slice of an observation's elements.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Frame<'a> {
    /// Bytes (pixels).
    U8(&'a [u8]),
    /// Floats.
    F32(&'a [f32]),
}

impl<'a> Frame<'a> {
    /// The last `frame_len` elements of `obs`: the newest frame of a stack (or all of a plain
    /// observation when `frame_len` is its length).
    pub fn newest(obs: &'a Obs, frame_len: usize) -> Frame<'a> {
        match &obs.data {
            rlrt_core::ObsData::U8(v) => Frame::U8(&v[v.len().saturating_sub(frame_len)..]),
            rlrt_core::ObsData::F32(v) => Frame::F32(&v[v.len().saturating_sub(frame_len)..]),
        }
    }

    /// Number of elements.
    pub fn len(&self) -> usize {
        match self {
            Frame::U8(v) => v.len(),
            Frame::F32(v) => v.len(),
        }
    }

    /// True when the frame has no elements.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A sampled mini-batch, observations already as network input (bytes scaled by `1/255`): the
/// learner's batch type.
pub use rlrt_nn::DqnBatch as Batch;

/// One stored transition, rebuilt as the agent saw it (for inspection and tests).
#[derive(Debug, Clone, PartialEq)]
pub struct StoredTransition {
    /// The stacked observation.
    pub obs: Obs,
    /// The action index.
    pub action: usize,
    /// The environment's reward.
    pub reward: f32,
    /// The reward learnt from.
    pub shaped_reward: f32,
    /// The stacked next observation.
    pub next_obs: Obs,
    /// `next_obs` is terminal.
    pub terminated: bool,
    /// The episode was cut after this transition.
    pub truncated: bool,
}

/// A replay buffer of (possibly stacked) observations that stores every frame once.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayBuffer {
    capacity: usize,
    stack: usize,
    frame_shape: Vec<usize>,
    frame_len: usize,
    frame_capacity: usize,
    frames: Frames,
    frames_written: u64,
    // Transitions: live ones are the absolute indices `first..end`, slot `t % capacity`.
    first: u64,
    end: u64,
    frame_of: Vec<u64>,
    position: Vec<u32>,
    actions: Vec<u32>,
    rewards: Vec<f32>,
    shaped: Vec<f32>,
    flags: Vec<u8>,
    // The open episode: its newest frame and that frame's position in the episode.
    open: bool,
    current_frame: u64,
    current_position: u32,
}

impl ReplayBuffer {
    /// A buffer of up to `capacity` transitions whose observations are stacks of `stack` frames
    /// of `frame_shape` (`stack = 1`: plain observations of that shape), of bytes when `bytes`.
    pub fn new(
        capacity: usize,
        stack: usize,
        frame_shape: &[usize],
        bytes: bool,
    ) -> Result<ReplayBuffer> {
        anyhow::ensure!(capacity >= 1, "replay capacity must be at least 1");
        anyhow::ensure!(stack >= 1, "stack depth must be at least 1");
        let frame_len = frame_shape.iter().product::<usize>();
        anyhow::ensure!(frame_len >= 1, "frames must have at least one element");
        let frame_capacity = capacity
            .checked_add(capacity.div_ceil(FRAME_HEADROOM) + stack + 1)
            .ok_or_else(|| {
                anyhow::anyhow!("replay buffer of {capacity} transitions is too large")
            })?;
        let element_bytes = if bytes { 1 } else { 4 };
        let needed = frame_capacity as u128 * frame_len as u128 * element_bytes
            + capacity as u128 * TRANSITION_BYTES as u128;
        let per_transition = (1.0 + 1.0 / FRAME_HEADROOM as f64)
            * (frame_len as u128 * element_bytes) as f64
            + TRANSITION_BYTES as f64;
        rlrt_core::memory::ensure_fits(
            &format!(
                "a replay buffer of {capacity} transitions ({} bytes each, frames of {frame_shape:?} {})",
                per_transition.round(),
                if bytes { "u8" } else { "f32" }
            ),
            needed,
            |available| {
                format!(
                    "about `replay_capacity: {}` fits (half the memory available, leaving the rest to the networks and the envs); lower replay_capacity",
                    ((available as f64 / 2.0) / per_transition) as u64
                )
            },
        )?;
        let elements = frame_capacity.checked_mul(frame_len).ok_or_else(|| {
            anyhow::anyhow!("replay buffer of {capacity} transitions is too large")
        })?;
        let frames = if bytes {
            Frames::U8(Vec::with_capacity(elements))
        } else {
            Frames::F32(Vec::with_capacity(elements))
        };
        Ok(ReplayBuffer {
            capacity,
            stack,
            frame_shape: frame_shape.to_vec(),
            frame_len,
            frame_capacity,
            frames,
            frames_written: 0,
            first: 0,
            end: 0,
            frame_of: Vec::with_capacity(capacity),
            position: Vec::with_capacity(capacity),
            actions: Vec::with_capacity(capacity),
            rewards: Vec::with_capacity(capacity),
            shaped: Vec::with_capacity(capacity),
            flags: Vec::with_capacity(capacity),
            open: false,
            current_frame: 0,
            current_position: 0,
        })
    }

    /// Number of live transitions.
    pub fn len(&self) -> usize {
        (self.end - self.first) as usize
    }

    /// True when no transition is stored.
    pub fn is_empty(&self) -> bool {
        self.end == self.first
    }

    /// Most transitions the buffer holds.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Frames per stacked observation.
    pub fn stack(&self) -> usize {
        self.stack
    }

    /// Elements of one stacked observation (network input).
    pub fn obs_len(&self) -> usize {
        self.stack * self.frame_len
    }

    /// Transitions pushed since the buffer was created (including dropped ones).
    pub fn pushed(&self) -> u64 {
        self.end
    }

    /// Bytes the buffer allocates when full (storage reserved at creation, all of it).
    pub fn memory_bytes(&self) -> usize {
        self.frame_capacity * self.frame_len * self.frames.element_bytes()
            + self.capacity * TRANSITION_BYTES
    }

    /// Starts an episode with its first frame (all elements of a non-stacked observation, or one
    /// frame of a stack).
    pub fn begin_episode(&mut self, first_frame: Frame<'_>) -> Result<()> {
        let frame = self.write_frame(first_frame)?;
        self.open = true;
        self.current_frame = frame;
        self.current_position = 0;
        Ok(())
    }

    /// Records a transition from the episode's current observation; `next_frame` is the newest
    /// frame of the next observation. A `terminated` or `truncated` transition ends the episode.
    pub fn push(
        &mut self,
        action: usize,
        reward: f32,
        shaped_reward: f32,
        next_frame: Frame<'_>,
        terminated: bool,
        truncated: bool,
    ) -> Result<()> {
        anyhow::ensure!(
            self.open,
            "replay: push() outside an episode (call begin_episode first)"
        );
        if self.len() == self.capacity {
            self.first += 1;
        }
        let slot = (self.end % self.capacity as u64) as usize;
        let flags = if terminated { TERMINATED } else { 0 } | if truncated { TRUNCATED } else { 0 };
        let record = (
            self.current_frame,
            self.current_position,
            action as u32,
            reward,
            shaped_reward,
            flags,
        );
        if slot == self.frame_of.len() {
            self.frame_of.push(record.0);
            self.position.push(record.1);
            self.actions.push(record.2);
            self.rewards.push(record.3);
            self.shaped.push(record.4);
            self.flags.push(record.5);
        } else {
            self.frame_of[slot] = record.0;
            self.position[slot] = record.1;
            self.actions[slot] = record.2;
            self.rewards[slot] = record.3;
            self.shaped[slot] = record.4;
            self.flags[slot] = record.5;
        }
        self.end += 1;
        self.current_frame = self.write_frame(next_frame)?;
        self.current_position = self.current_position.saturating_add(1);
        self.open = !(terminated || truncated);
        Ok(())
    }

    /// Writes one frame into the ring, dropping the transitions that needed the frame it replaces;
    /// returns its absolute index.
    fn write_frame(&mut self, data: Frame<'_>) -> Result<u64> {
        let index = self.frames_written;
        let slot = (index % self.frame_capacity as u64) as usize;
        let at = slot * self.frame_len;
        let n = self.frame_len;
        match (&mut self.frames, data) {
            (Frames::U8(store), Frame::U8(src)) if src.len() == n => write_slot(store, at, src),
            (Frames::F32(store), Frame::F32(src)) if src.len() == n => write_slot(store, at, src),
            _ => anyhow::bail!(
                "replay: expected a frame of {} {} elements, got {} {}",
                n,
                if matches!(self.frames, Frames::U8(_)) {
                    "u8"
                } else {
                    "f32"
                },
                data.len(),
                if matches!(data, Frame::U8(_)) {
                    "u8"
                } else {
                    "f32"
                },
            ),
        }
        self.frames_written += 1;
        // Frames older than this are gone now; so are the transitions that need them.
        let oldest_kept = self
            .frames_written
            .saturating_sub(self.frame_capacity as u64);
        while self.first < self.end && self.oldest_frame(self.first) < oldest_kept {
            self.first += 1;
        }
        Ok(index)
    }

    /// The oldest frame transition `t` (absolute) needs.
    fn oldest_frame(&self, t: u64) -> u64 {
        let slot = (t % self.capacity as u64) as usize;
        self.frame_of[slot] - (self.stack as u64 - 1).min(self.position[slot] as u64)
    }

    /// The absolute frame indices of the stack ending at frame `newest` at episode position
    /// `position`, oldest first (reset padding repeats the episode's first frame).
    fn stack_frames(&self, newest: u64, position: u64) -> impl Iterator<Item = u64> + '_ {
        let k = self.stack as u64;
        (0..k).map(move |j| newest - (k - 1 - j).min(position))
    }

    /// Writes the stack ending at frame `newest` as network input into `out` (`obs_len` values).
    fn stack_into(&self, newest: u64, position: u64, out: &mut [f32]) {
        let n = self.frame_len;
        for (chunk, frame) in out
            .chunks_exact_mut(n)
            .zip(self.stack_frames(newest, position))
        {
            let at = (frame % self.frame_capacity as u64) as usize * n;
            match &self.frames {
                Frames::U8(v) => chunk
                    .iter_mut()
                    .zip(&v[at..at + n])
                    .for_each(|(o, &b)| *o = b as f32 * (1.0 / 255.0)),
                Frames::F32(v) => chunk.copy_from_slice(&v[at..at + n]),
            }
        }
    }

    /// The stack ending at frame `newest` as an observation.
    fn stack_obs(&self, newest: u64, position: u64) -> Obs {
        let n = self.frame_len;
        let mut shape = if self.stack > 1 {
            vec![self.stack]
        } else {
            vec![]
        };
        shape.extend_from_slice(&self.frame_shape);
        let frames: Vec<usize> = self
            .stack_frames(newest, position)
            .map(|f| (f % self.frame_capacity as u64) as usize * n)
            .collect();
        match &self.frames {
            Frames::U8(v) => Obs::u8(
                &shape,
                frames
                    .iter()
                    .flat_map(|&at| v[at..at + n].iter().copied())
                    .collect(),
            ),
            Frames::F32(v) => Obs::f32(
                &shape,
                frames
                    .iter()
                    .flat_map(|&at| v[at..at + n].iter().copied())
                    .collect(),
            ),
        }
    }

    /// The `i`-th live transition, oldest first, rebuilt.
    pub fn get(&self, i: usize) -> Option<StoredTransition> {
        if i >= self.len() {
            return None;
        }
        let slot = ((self.first + i as u64) % self.capacity as u64) as usize;
        let (frame, position) = (self.frame_of[slot], self.position[slot] as u64);
        Some(StoredTransition {
            obs: self.stack_obs(frame, position),
            action: self.actions[slot] as usize,
            reward: self.rewards[slot],
            shaped_reward: self.shaped[slot],
            next_obs: self.stack_obs(frame + 1, position + 1),
            terminated: self.flags[slot] & TERMINATED != 0,
            truncated: self.flags[slot] & TRUNCATED != 0,
        })
    }

    /// Draws `n` transitions uniformly (with replacement) from `rng`.
    pub fn sample(&self, n: usize, rng: &mut impl Rng) -> Batch {
        assert!(!self.is_empty(), "replay: sample() from an empty buffer");
        let len = self.obs_len();
        let mut batch = Batch {
            obs: vec![0.0; n * len],
            actions: Vec::with_capacity(n),
            rewards: Vec::with_capacity(n),
            next_obs: vec![0.0; n * len],
            terminated: Vec::with_capacity(n),
        };
        for i in 0..n {
            let t = self.first + rng.gen_range(0..self.len() as u64);
            let slot = (t % self.capacity as u64) as usize;
            let (frame, position) = (self.frame_of[slot], self.position[slot] as u64);
            self.stack_into(frame, position, &mut batch.obs[i * len..(i + 1) * len]);
            self.stack_into(
                frame + 1,
                position + 1,
                &mut batch.next_obs[i * len..(i + 1) * len],
            );
            batch.actions.push(self.actions[slot] as usize);
            batch.rewards.push(self.shaped[slot]);
            batch.terminated.push(self.flags[slot] & TERMINATED != 0);
        }
        batch
    }

    /// Writes the whole buffer in a compact little-endian binary form, ending with a CRC-32 of
    /// everything before it.
    pub fn write_to(&self, w: &mut impl Write) -> Result<()> {
        let mut w = Checksummed::new(w);
        w.write_all(MAGIC)?;
        for v in self
            .header()
            .into_iter()
            .chain(self.frame_shape.iter().map(|&d| d as u64))
        {
            w.write_all(&v.to_le_bytes())?;
        }
        match &self.frames {
            Frames::U8(v) => w.write_all(v)?,
            Frames::F32(v) => write_le(&mut w, v.iter().map(|x| x.to_le_bytes()))?,
        }
        write_le(&mut w, self.frame_of.iter().map(|x| x.to_le_bytes()))?;
        write_le(&mut w, self.position.iter().map(|x| x.to_le_bytes()))?;
        write_le(&mut w, self.actions.iter().map(|x| x.to_le_bytes()))?;
        write_le(&mut w, self.rewards.iter().map(|x| x.to_le_bytes()))?;
        write_le(&mut w, self.shaped.iter().map(|x| x.to_le_bytes()))?;
        w.write_all(&self.flags)?;
        let crc = w.hasher.clone().finalize();
        w.inner.write_all(&crc.to_le_bytes())?;
        Ok(())
    }

    /// The header fields, in file order.
    fn header(&self) -> [u64; HEADER_FIELDS] {
        [
            self.capacity as u64,
            self.stack as u64,
            self.frame_shape.len() as u64,
            matches!(self.frames, Frames::U8(_)) as u64,
            self.frames_written,
            self.first,
            self.end,
            self.open as u64,
            self.current_frame,
            self.current_position as u64,
            self.frames.len() as u64,
            self.frame_of.len() as u64,
        ]
    }

    /// Writes the buffer to `path` and syncs it to disk; errors name the file.
    pub fn save(&self, path: &Path) -> Result<()> {
        let write = || -> Result<()> {
            let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
            self.write_to(&mut w)?;
            w.into_inner().map_err(|e| e.into_error())?.sync_all()?;
            Ok(())
        };
        write().with_context(|| format!("writing the replay buffer {}", path.display()))
    }

    /// Reads a buffer saved by [`ReplayBuffer::save`] for an agent with `n_actions` actions,
    /// checking it whole before it is used; errors name the file and say what is wrong.
    pub fn load(path: &Path, n_actions: usize) -> Result<ReplayBuffer> {
        let read = || -> Result<ReplayBuffer> {
            let file = std::fs::File::open(path)?;
            let len = file.metadata()?.len();
            let buf = ReplayBuffer::read_checked(&mut std::io::BufReader::new(file), Some(len))?;
            buf.check_actions(n_actions)?;
            Ok(buf)
        };
        read().with_context(|| {
            format!(
                "the replay buffer {} cannot be used (delete the checkpoint to restart the stage, or restore the file)",
                path.display()
            )
        })
    }

    /// Reads a buffer written by [`ReplayBuffer::write_to`], checking its checksum and every
    /// index in it.
    pub fn read_from(r: &mut impl Read) -> Result<ReplayBuffer> {
        ReplayBuffer::read_checked(r, None)
    }

    /// [`ReplayBuffer::read_from`], also checking that the input is `len` bytes long when known
    /// (before any storage is allocated).
    fn read_checked(r: &mut impl Read, len: Option<u64>) -> Result<ReplayBuffer> {
        let mut r = Checksummed::new(r);
        let checksummed = read_magic(&mut r)?;
        let header = SavedHeader::read(&mut r)?;
        if let Some(len) = len {
            let expected = header.file_len(checksummed);
            anyhow::ensure!(
                expected == len as u128,
                "the file has {len} bytes but its header describes {expected} (truncated or overwritten?)"
            );
        }
        let mut buf = header.empty_buffer()?;
        buf.read_storage(&mut r, header.n_frames, header.n_slots)?;
        if checksummed {
            r.check_trailer()?;
        }
        header.restore_cursors(&mut buf);
        buf.check_indices()?;
        Ok(buf)
    }

    /// Reads the stored transitions after the header: `n_frames` frame elements, then each of
    /// the `n_slots` slots' fields, array by array.
    fn read_storage(&mut self, r: &mut impl Read, n_frames: u64, n_slots: u64) -> Result<()> {
        match &mut self.frames {
            Frames::U8(v) => {
                v.resize(n_frames as usize, 0);
                r.read_exact(v)?;
            }
            Frames::F32(v) => v.extend(read_le::<4>(r, n_frames as usize)?.map(f32::from_le_bytes)),
        }
        let n = n_slots as usize;
        self.frame_of
            .extend(read_le::<8>(r, n)?.map(u64::from_le_bytes));
        self.position
            .extend(read_le::<4>(r, n)?.map(u32::from_le_bytes));
        self.actions
            .extend(read_le::<4>(r, n)?.map(u32::from_le_bytes));
        self.rewards
            .extend(read_le::<4>(r, n)?.map(f32::from_le_bytes));
        self.shaped
            .extend(read_le::<4>(r, n)?.map(f32::from_le_bytes));
        self.flags.resize(n, 0);
        r.read_exact(&mut self.flags)?;
        Ok(())
    }

    /// Checks that every frame a live transition or the open episode refers to is in the ring,
    /// and that the flags and rewards are valid: what [`ReplayBuffer::sample`] relies on.
    fn check_indices(&self) -> Result<()> {
        let oldest_kept = self
            .frames_written
            .saturating_sub(self.frame_capacity as u64);
        for t in self.first..self.end {
            let slot = (t % self.capacity as u64) as usize;
            let (frame, position) = (self.frame_of[slot], self.position[slot] as u64);
            let back = (self.stack as u64 - 1).min(position);
            anyhow::ensure!(
                frame >= back
                    && frame - back >= oldest_kept
                    && frame
                        .checked_add(1)
                        .is_some_and(|next| next < self.frames_written),
                "transition {t} refers to frame {frame} (position {position}), outside the frames \
                 {oldest_kept}..{} the buffer holds",
                self.frames_written
            );
            anyhow::ensure!(
                self.flags[slot] & !(TERMINATED | TRUNCATED) == 0,
                "transition {t} has invalid flags {}",
                self.flags[slot]
            );
            anyhow::ensure!(
                self.rewards[slot].is_finite() && self.shaped[slot].is_finite(),
                "transition {t} has a non-finite reward ({}, shaped {})",
                self.rewards[slot],
                self.shaped[slot]
            );
        }
        if self.open {
            anyhow::ensure!(
                self.frames_written >= 1 && self.current_frame == self.frames_written - 1,
                "the open episode's frame {} is not the newest frame ({} written)",
                self.current_frame,
                self.frames_written
            );
        }
        Ok(())
    }

    /// Checks that every live transition's action is below `n_actions`.
    pub fn check_actions(&self, n_actions: usize) -> Result<()> {
        for t in self.first..self.end {
            let slot = (t % self.capacity as u64) as usize;
            anyhow::ensure!(
                (self.actions[slot] as usize) < n_actions,
                "transition {t} has action {}, but the agent has {n_actions} actions",
                self.actions[slot]
            );
        }
        Ok(())
    }
}

/// Number of `u64` header fields after the magic number.
const HEADER_FIELDS: usize = 12;
/// Most axes a stored frame may have.
const MAX_RANK: u64 = 8;
/// Bytes of the trailing CRC-32.
const CHECKSUM_BYTES: u128 = 4;

/// A reader or writer that keeps a CRC-32 of the bytes that pass through it.
struct Checksummed<T> {
    inner: T,
    hasher: crc32fast::Hasher,
}

impl<T> Checksummed<T> {
    fn new(inner: T) -> Self {
        Checksummed {
            inner,
            hasher: crc32fast::Hasher::new(),
        }
    }
}

impl<W: Write> Write for Checksummed<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.hasher.update(&buf[..n]);
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

impl<R: Read> Read for Checksummed<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.hasher.update(&buf[..n]);
        Ok(n)
    }
}

impl<R: Read> Checksummed<R> {
    /// Reads the stored CRC-32 that follows the bytes read so far and checks it against them.
    fn check_trailer(&mut self) -> Result<()> {
        let computed = self.hasher.clone().finalize();
        let mut stored = [0u8; 4];
        self.inner
            .read_exact(&mut stored)
            .context("the file ends before its checksum")?;
        anyhow::ensure!(
            u32::from_le_bytes(stored) == computed,
            "its checksum does not match its contents (the file was changed or damaged)"
        );
        Ok(())
    }
}

/// Reads a saved buffer's first bytes: whether it ends with a checksum (version 2) or not
/// (version 1, otherwise the same).
fn read_magic(r: &mut impl Read) -> Result<bool> {
    let mut magic = [0u8; 8];
    r.read_exact(&mut magic)
        .context("the file is shorter than its header")?;
    Ok(match &magic {
        m if m == MAGIC => true,
        m if m == MAGIC_V1 => false,
        _ => anyhow::bail!(
            "not an rlrt replay buffer (or a different version): it does not start with {:?}",
            std::str::from_utf8(MAGIC).unwrap_or_default()
        ),
    })
}

/// The header of a saved buffer, as read: [`ReplayBuffer::header`]'s fields and the frame
/// shape.
struct SavedHeader {
    capacity: u64,
    stack: u64,
    /// 1 for `u8` frames, 0 for `f32`.
    bytes: u64,
    frames_written: u64,
    first: u64,
    end: u64,
    /// 1 while an episode is open.
    open: u64,
    current_frame: u64,
    current_position: u64,
    /// Frame elements stored.
    n_frames: u64,
    /// Transition slots stored.
    n_slots: u64,
    frame_shape: Vec<usize>,
}

impl SavedHeader {
    /// Reads the header fields and the frame shape that follows them, checking the frame
    /// rank and the two flags.
    fn read(r: &mut impl Read) -> Result<SavedHeader> {
        let mut h = [0u64; HEADER_FIELDS];
        for v in h.iter_mut() {
            *v = read_u64(r).context("the file is shorter than its header")?;
        }
        let [capacity, stack, rank, bytes, frames_written, first, end, open, current_frame, current_position, n_frames, n_slots] =
            h;
        anyhow::ensure!(
            (1..=MAX_RANK).contains(&rank) && bytes <= 1 && open <= 1,
            "the header is invalid (frame rank {rank}, byte flag {bytes}, open flag {open})"
        );
        let frame_shape: Vec<usize> = (0..rank)
            .map(|_| read_u64(r).map(|d| d as usize))
            .collect::<Result<_>>()
            .context("the file is shorter than its header")?;
        Ok(SavedHeader {
            capacity,
            stack,
            bytes,
            frames_written,
            first,
            end,
            open,
            current_frame,
            current_position,
            n_frames,
            n_slots,
            frame_shape,
        })
    }

    /// The length in bytes of the file this header describes (`checksummed`: with the
    /// trailing CRC-32).
    fn file_len(&self, checksummed: bool) -> u128 {
        let element_bytes: u128 = if self.bytes == 1 { 1 } else { 4 };
        let header_bytes = (MAGIC.len() + 8 * (HEADER_FIELDS + self.frame_shape.len())) as u128;
        header_bytes
            + self.n_frames as u128 * element_bytes
            + self.n_slots as u128 * TRANSITION_BYTES as u128
            + if checksummed { CHECKSUM_BYTES } else { 0 }
    }

    /// An empty buffer of the header's capacity, stack and frame shape, once the header's
    /// counts are checked against each other.
    fn empty_buffer(&self) -> Result<ReplayBuffer> {
        let &SavedHeader {
            capacity,
            stack,
            frames_written,
            first,
            end,
            current_position,
            n_frames,
            n_slots,
            ..
        } = self;
        anyhow::ensure!(
            capacity >= 1
                && stack >= 1
                && capacity <= usize::MAX as u64
                && stack <= usize::MAX as u64,
            "the header is invalid (capacity {capacity}, stack {stack})"
        );
        let buf = ReplayBuffer::new(
            capacity as usize,
            stack as usize,
            &self.frame_shape,
            self.bytes == 1,
        )?;
        let frames_stored = frames_written.min(buf.frame_capacity as u64);
        anyhow::ensure!(
            n_frames == frames_stored.saturating_mul(buf.frame_len as u64)
                && n_slots == end.min(capacity)
                && first <= end
                && end - first <= capacity
                && current_position <= u32::MAX as u64,
            "the header is inconsistent ({n_frames} frame elements for {frames_written} frames, \
             {n_slots} slots, transitions {first}..{end}, capacity {capacity})"
        );
        Ok(buf)
    }

    /// Sets `buf`'s counters and open episode to the header's.
    fn restore_cursors(&self, buf: &mut ReplayBuffer) {
        buf.frames_written = self.frames_written;
        buf.first = self.first;
        buf.end = self.end;
        buf.open = self.open == 1;
        buf.current_frame = self.current_frame;
        buf.current_position = self.current_position as u32;
    }
}

/// First bytes of a saved replay buffer (format version 2: version 1 with a trailing CRC-32).
const MAGIC: &[u8; 8] = b"RLRTRPL2";
/// First bytes of a replay buffer saved in format version 1 (no checksum), still read.
const MAGIC_V1: &[u8; 8] = b"RLRTRPL1";

/// Writes `src` at element `at` of a ring that grows by appending until full.
fn write_slot<T: Copy>(store: &mut Vec<T>, at: usize, src: &[T]) {
    if at == store.len() {
        store.extend_from_slice(src);
    } else {
        store[at..at + src.len()].copy_from_slice(src);
    }
}

fn write_le<const N: usize>(
    w: &mut impl Write,
    items: impl Iterator<Item = [u8; N]>,
) -> Result<()> {
    for b in items {
        w.write_all(&b)?;
    }
    Ok(())
}

fn read_u64(r: &mut impl Read) -> Result<u64> {
    let mut b = [0u8; 8];
    r.read_exact(&mut b)?;
    Ok(u64::from_le_bytes(b))
}

fn read_le<const N: usize>(r: &mut impl Read, n: usize) -> Result<impl Iterator<Item = [u8; N]>> {
    let mut bytes = vec![0u8; n * N];
    r.read_exact(&mut bytes)?;
    Ok((0..n).map(move |i| {
        bytes[i * N..(i + 1) * N]
            .try_into()
            .expect("chunk of N bytes")
    }))
}
