//! Replay of per-environment streams, sampled as `B` segments of `T` consecutive steps
//! (`T = N + 1` for TAAC's N-step compare-through target, 2 for one-step methods).
//!
//! Each environment writes its own ring buffer, so a segment never mixes two streams.
//! Segments may straddle episode boundaries, as in the paper; the `terminated` and
//! `truncated` flags of every row say where one episode ends. Every row also keeps the
//! observation that followed it, which for the last step of a truncated episode is the
//! final observation the target must bootstrap from (the next row already belongs to the
//! next episode).

use faer::Mat;
use rand::RngExt as _;

/// One environment step as stored.
#[derive(Clone, Copy, Debug)]
pub struct Transition<'a> {
    /// Observation `s_t`.
    pub obs: &'a [f32],
    /// The previous executed action `a_{t-1}` (zero at an episode's first step).
    pub prev_action: &'a [f32],
    /// The executed action `a_t`.
    pub action: &'a [f32],
    /// The rollout switch `b_t` (true: the new action was taken).
    pub switched: bool,
    /// Reward for the transition.
    pub reward: f32,
    /// `s_{t+1}` is terminal.
    pub terminated: bool,
    /// The time limit ended the episode after this step.
    pub truncated: bool,
    /// The observation after the step, `s_{t+1}`.
    pub next_obs: &'a [f32],
    /// Environment frames the row spans: 1, or the frames an action was held open-loop
    /// (SAC-Nrep, SAC-Krep), whose discounted rewards `reward` sums.
    pub frames: u16,
}

/// One environment's ring buffer. Its columns hold the filled rows only: they grow
/// from slot 0 until the capacity, then the oldest row is overwritten, so a
/// checkpoint of an early run carries what it stored and no padding.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
struct Stream {
    obs: Vec<f32>,
    next_obs: Vec<f32>,
    prev_action: Vec<f32>,
    action: Vec<f32>,
    reward: Vec<f32>,
    flags: Vec<u8>,
    /// Frames per row; empty in checkpoints written before it existed (all rows 1).
    #[serde(default)]
    frames: Vec<u16>,
    /// Next slot to write.
    head: usize,
    /// Filled slots.
    len: usize,
}

impl Stream {
    /// Reserves the columns' growth up to `capacity` rows.
    fn reserve(&mut self, capacity: usize, obs_dim: usize, act_dim: usize) {
        let more = capacity.saturating_sub(self.len);
        self.obs.reserve_exact(more * obs_dim);
        self.next_obs.reserve_exact(more * obs_dim);
        self.prev_action.reserve_exact(more * act_dim);
        self.action.reserve_exact(more * act_dim);
        self.reward.reserve_exact(more);
        self.flags.reserve_exact(more);
        self.frames.reserve_exact(more);
    }
}

const SWITCHED: u8 = 1;
const TERMINATED: u8 = 2;
const TRUNCATED: u8 = 4;

/// A sampled mini-batch: row `seg * T + t` is step `t` of segment `seg`.
#[derive(Clone, Debug)]
pub struct SegmentBatch {
    /// Segments `B`.
    pub segments: usize,
    /// Steps per segment `T`.
    pub length: usize,
    /// `s_t`, `B*T x obs_dim`.
    pub obs: Mat<f32>,
    /// `s_{t+1}`, `B*T x obs_dim`.
    pub next_obs: Mat<f32>,
    /// `a_{t-1}`, `B*T x act_dim`.
    pub prev_action: Mat<f32>,
    /// `a_t`, `B*T x act_dim`.
    pub action: Mat<f32>,
    /// Rewards, `B*T`.
    pub reward: Vec<f32>,
    /// Rollout switches, `B*T`.
    pub switched: Vec<bool>,
    /// Terminal flags, `B*T`.
    pub terminated: Vec<bool>,
    /// Truncation flags, `B*T`.
    pub truncated: Vec<bool>,
    /// Frames each row spans, `B*T` (see [`Transition::frames`]).
    pub frames: Vec<u16>,
    /// Which environment each segment came from, `B`.
    pub env: Vec<usize>,
}

impl SegmentBatch {
    /// Its rows, checked against the `rows` single transitions (segments of length 1,
    /// or segments laid end to end) a learner's work space was sized for.
    ///
    /// # Panics
    /// If the batch holds another number of rows: a learner fed a batch of another
    /// configuration, a bug in the trainer.
    pub fn rows(&self, rows: usize) -> usize {
        assert_eq!(self.segments * self.length, rows, "batch rows");
        rows
    }
}

/// Replay over several environments' streams.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Replay {
    streams: Vec<Stream>,
    capacity: usize,
    obs_dim: usize,
    act_dim: usize,
}

impl Replay {
    /// `envs` streams of `capacity` steps each (reserved, not yet touched).
    pub fn new(envs: usize, capacity: usize, obs_dim: usize, act_dim: usize) -> Self {
        let mut replay = Self::empty_like(envs, capacity, obs_dim, act_dim);
        for s in &mut replay.streams {
            s.reserve(capacity, obs_dim, act_dim);
        }
        replay
    }

    fn empty_like(envs: usize, capacity: usize, obs_dim: usize, act_dim: usize) -> Self {
        let stream = Stream {
            obs: Vec::new(),
            next_obs: Vec::new(),
            prev_action: Vec::new(),
            action: Vec::new(),
            reward: Vec::new(),
            flags: Vec::new(),
            frames: Vec::new(),
            head: 0,
            len: 0,
        };
        Self {
            streams: vec![stream; envs],
            capacity,
            obs_dim,
            act_dim,
        }
    }

    /// The same streams, capacity and dimensions with no rows: what a checkpoint's
    /// structure is compared on, without its bulk.
    pub fn shape(&self) -> Self {
        Self::empty_like(
            self.streams.len(),
            self.capacity,
            self.obs_dim,
            self.act_dim,
        )
    }

    /// The most bytes the replay's rows can take in a binary checkpoint: every stream
    /// full, each row's floats at four bytes, its flags at one and its frame count at up
    /// to three (a varint), and each column's length prefix.
    pub fn max_bytes(&self) -> u64 {
        let row = 4 * (2 * self.obs_dim + 2 * self.act_dim + 1) + 1 + 3;
        let stream = self.capacity * row + 7 * 10 + 2 * 10;
        (self.streams.len() * stream) as u64
    }

    /// Brings a replay read from a checkpoint to the form [`Replay::push`] expects: the
    /// columns of a JSON checkpoint (older builds) held every slot, zeros included, and
    /// those from before the frames column none of it; both are cut or filled to the
    /// filled rows. Then the growth up to the capacity is reserved. Call after
    /// [`Replay::check`].
    pub fn settle(&mut self) {
        let (o, a, cap) = (self.obs_dim, self.act_dim, self.capacity);
        for s in &mut self.streams {
            let n = s.len;
            s.obs.truncate(n * o);
            s.next_obs.truncate(n * o);
            s.prev_action.truncate(n * a);
            s.action.truncate(n * a);
            s.reward.truncate(n);
            s.flags.truncate(n);
            s.frames.resize(n, 1);
            s.reserve(cap, o, a);
        }
    }

    /// Checks what a checkpoint's structure cannot: every stream's position and fill
    /// are inside its capacity and agree (a stream fills from slot 0, so until full its
    /// next slot is its length), flags hold known bits only, and every stored row ran
    /// at least one frame.
    ///
    /// # Errors
    /// The first stream that breaks one, named.
    pub fn check(&self) -> Result<(), crate::error::Error> {
        use crate::error::Error;
        let (o, a, cap) = (self.obs_dim, self.act_dim, self.capacity);
        for (e, s) in self.streams.iter().enumerate() {
            // the filled rows, or (a JSON checkpoint) every slot; frames may be absent
            let rows = |column: usize, width: usize| {
                s.len.checked_mul(width) == Some(column)
                    || (cap.checked_mul(width) == Some(column) && cap > s.len)
            };
            let sized = [(s.obs.len(), o), (s.next_obs.len(), o)]
                .into_iter()
                .chain([(s.prev_action.len(), a), (s.action.len(), a)])
                .chain([(s.reward.len(), 1), (s.flags.len(), 1)])
                .all(|(n, w)| rows(n, w))
                && (s.frames.is_empty() || rows(s.frames.len(), 1));
            if !sized {
                return Err(Error::BadFile(format!(
                    "its replay stream {e} has columns of another length than its {} rows",
                    s.len
                )));
            }
            let placed = s.len <= cap && s.head < cap.max(1) && (s.len == cap || s.head == s.len);
            let flags = s
                .flags
                .iter()
                .all(|f| f & !(SWITCHED | TERMINATED | TRUNCATED) == 0);
            let frames = s.frames.iter().take(s.len).all(|&f| f >= 1);
            if !(placed && flags && frames) {
                return Err(Error::BadFile(format!(
                    "its replay stream {e} is inconsistent (next slot {}, {} rows of {cap}{}{})",
                    s.head,
                    s.len,
                    if flags { "" } else { ", unknown flags" },
                    if frames { "" } else { ", a row of zero frames" }
                )));
            }
        }
        Ok(())
    }

    /// Steps stored in all streams.
    pub fn len(&self) -> usize {
        self.streams.iter().map(|s| s.len).sum()
    }

    /// True when nothing is stored.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Appends a step to environment `env`'s stream, overwriting its oldest when full.
    ///
    /// # Panics
    /// If `env` is out of range or a slice has the wrong length.
    pub fn push(&mut self, env: usize, t: &Transition<'_>) {
        let (o, a, cap) = (self.obs_dim, self.act_dim, self.capacity);
        assert!(
            t.obs.len() == o && t.next_obs.len() == o,
            "observation length"
        );
        assert!(
            t.action.len() == a && t.prev_action.len() == a,
            "action length"
        );
        let s = &mut self.streams[env];
        let i = s.head;
        let flags = (u8::from(t.switched) * SWITCHED)
            | (u8::from(t.terminated) * TERMINATED)
            | (u8::from(t.truncated) * TRUNCATED);
        if s.len < cap {
            // still filling: slot i is the next row of every column
            s.obs.extend_from_slice(t.obs);
            s.next_obs.extend_from_slice(t.next_obs);
            s.prev_action.extend_from_slice(t.prev_action);
            s.action.extend_from_slice(t.action);
            s.reward.push(t.reward);
            s.flags.push(flags);
            s.frames.push(t.frames);
            s.len += 1;
        } else {
            s.obs[i * o..(i + 1) * o].copy_from_slice(t.obs);
            s.next_obs[i * o..(i + 1) * o].copy_from_slice(t.next_obs);
            s.prev_action[i * a..(i + 1) * a].copy_from_slice(t.prev_action);
            s.action[i * a..(i + 1) * a].copy_from_slice(t.action);
            s.reward[i] = t.reward;
            s.flags[i] = flags;
            s.frames[i] = t.frames;
        }
        s.head = (i + 1) % cap;
    }

    /// A batch buffer for `segments` segments of `length` steps.
    pub fn batch(&self, segments: usize, length: usize) -> SegmentBatch {
        let rows = segments * length;
        SegmentBatch {
            segments,
            length,
            obs: Mat::zeros(rows, self.obs_dim),
            next_obs: Mat::zeros(rows, self.obs_dim),
            prev_action: Mat::zeros(rows, self.act_dim),
            action: Mat::zeros(rows, self.act_dim),
            reward: vec![0.0; rows],
            switched: vec![false; rows],
            terminated: vec![false; rows],
            truncated: vec![false; rows],
            frames: vec![1; rows],
            env: vec![0; segments],
        }
    }

    /// Number of segments of `length` steps that can start in each stream.
    fn starts(&self, length: usize) -> impl Iterator<Item = usize> + '_ {
        self.streams
            .iter()
            .map(move |s| (s.len + 1).saturating_sub(length))
    }

    /// Fills `batch` with segments drawn uniformly over every valid start in every stream.
    /// Returns false (and leaves `batch` alone) while no stream holds `batch.length` steps.
    pub fn sample(&self, batch: &mut SegmentBatch, rng: &mut impl rand::Rng) -> bool {
        let total: usize = self.starts(batch.length).sum();
        if total == 0 {
            return false;
        }
        let (o, a, t_len) = (self.obs_dim, self.act_dim, batch.length);
        for seg in 0..batch.segments {
            // pick a start uniformly among all of them, then find its stream
            let mut k = rng.random_range(0..total);
            let (env, start) = self
                .starts(t_len)
                .enumerate()
                .find_map(|(env, n)| {
                    if k < n {
                        Some((env, k))
                    } else {
                        k -= n;
                        None
                    }
                })
                .unwrap_or((0, 0));
            let s = &self.streams[env];
            batch.env[seg] = env;
            let oldest = (s.head + self.capacity - s.len) % self.capacity;
            for t in 0..t_len {
                let i = (oldest + start + t) % self.capacity;
                let row = seg * t_len + t;
                for d in 0..o {
                    batch.obs[(row, d)] = s.obs[i * o + d];
                    batch.next_obs[(row, d)] = s.next_obs[i * o + d];
                }
                for d in 0..a {
                    batch.prev_action[(row, d)] = s.prev_action[i * a + d];
                    batch.action[(row, d)] = s.action[i * a + d];
                }
                batch.reward[row] = s.reward[i];
                batch.switched[row] = s.flags[i] & SWITCHED != 0;
                batch.terminated[row] = s.flags[i] & TERMINATED != 0;
                batch.truncated[row] = s.flags[i] & TRUNCATED != 0;
                batch.frames[row] = s.frames[i];
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// Env `e` writes observations `1000 e + t`; episodes of 5 steps, alternately
    /// truncated and terminated.
    fn filled(envs: usize, steps: usize, capacity: usize) -> Replay {
        let mut r = Replay::new(envs, capacity, 1, 1);
        for e in 0..envs {
            for t in 0..steps {
                let obs = [(1000 * e + t) as f32];
                let next = [(1000 * e + t) as f32 + 0.5];
                let end = t % 5 == 4;
                let tr = Transition {
                    obs: &obs,
                    prev_action: &[t as f32],
                    action: &[t as f32 + 1.0],
                    switched: t.is_multiple_of(2),
                    reward: t as f32,
                    terminated: end && (t / 5) % 2 == 1,
                    truncated: end && (t / 5) % 2 == 0,
                    next_obs: &next,
                    frames: 1 + (t % 3) as u16,
                };
                r.push(e, &tr);
            }
        }
        r
    }

    #[test]
    fn segments_stay_in_one_stream_and_are_consecutive() {
        let r = filled(3, 40, 16); // wrapped: each stream keeps steps 24..40
        let mut b = r.batch(64, 4);
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(0);
        assert!(r.sample(&mut b, &mut rng));
        for seg in 0..64 {
            let first = b.obs[(seg * 4, 0)] as usize;
            let env = first / 1000;
            assert_eq!(env, b.env[seg]);
            for t in 0..4 {
                let v = b.obs[(seg * 4 + t, 0)] as usize;
                assert_eq!(v, first + t, "consecutive within env {env}");
                assert!(v % 1000 >= 24, "only what the ring still holds");
                assert_eq!(b.next_obs[(seg * 4 + t, 0)], v as f32 + 0.5);
            }
        }
        let envs: std::collections::BTreeSet<_> = b.env.iter().copied().collect();
        assert_eq!(envs.len(), 3, "every stream is sampled");
    }

    #[test]
    fn episode_ends_are_flagged_and_keep_the_final_observation() {
        let r = filled(1, 12, 100);
        let mut b = r.batch(200, 2);
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(1);
        r.sample(&mut b, &mut rng);
        let mut saw_truncated = false;
        for row in 0..400 {
            let t = b.obs[(row, 0)] as usize;
            assert_eq!(b.truncated[row], t == 4, "step {t}");
            assert_eq!(b.terminated[row], t == 9, "step {t}");
            assert_eq!(b.switched[row], t.is_multiple_of(2));
            assert_eq!(usize::from(b.frames[row]), 1 + t % 3);
            if b.truncated[row] {
                saw_truncated = true;
                // the final observation of the truncated episode, not the next episode's first
                assert_eq!(b.next_obs[(row, 0)], 4.5);
            }
        }
        assert!(saw_truncated);
    }

    #[test]
    fn nothing_to_sample_until_a_segment_fits() {
        let r = filled(2, 3, 10);
        let mut b = r.batch(4, 4);
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(2);
        assert!(!r.sample(&mut b, &mut rng));
        assert_eq!(r.len(), 6);
        let r = filled(2, 4, 10);
        assert!(r.sample(&mut b, &mut rng));
    }
}
