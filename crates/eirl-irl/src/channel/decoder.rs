//! The command channel through the real EEG decoder (docs/method.md §8; cargo feature `decoder`).
//!
//! A [`DecoderPool`] holds the decoder (`eirl_graph::Decoder`) and held-out EEG, either as
//! **windows** (each one decoder window long, with an id and a class label) or as whole
//! **recordings** (each with an id, a class label and its samples). A [`DecoderChannel`] draws
//! from the pool for one run:
//!
//! - an intended action `a` picks, uniformly, a recording (or window) whose label is a class the
//!   decoder maps to `a`, then, uniformly, a start offset `t = j·hop` with
//!   `t + N + (k − 1)·hop ≤ len` (`N` the decoder's window, `k` the votes; a window of the window
//!   pool has the one offset 0);
//! - [`VoteMode::Consecutive`] (recordings only): the `k` windows at `t, t + hop, …,
//!   t + (k − 1)·hop` are decoded — consecutive windows of one signal, as an online system sees
//!   them; [`VoteMode::Independent`]: each of the `k` windows makes its own pick (with `k = 1`
//!   offsets);
//! - the plurality decoded class is executed (ties to the largest logit summed over the `k`
//!   windows, then to the earliest-decoded: the rule of [`Voting`](crate::Voting)).
//!
//! Every pick draws one `u64` from the trial's random stream, mixes it with the pool's seed
//! (SplitMix64's finaliser) and takes the recording as that number modulo the candidates, the
//! offset as its re-mix modulo the offsets (the modulo bias is below 2⁻⁵⁰ for any real pool, so
//! the picks are uniform for [`DecoderChannel::accuracy`]). A window's decoded class and logits
//! are computed the first time it is picked and cached by (recording, offset index) for the run.
//!
//! **Window ids.** A step records the id of the first window of its command: for the window pool
//! the window's own id; for recordings `window_id(recording id, t) = id · 2³² + t`, from which
//! [`split_window_id`] recovers both (recording ids and lengths must be below 2³², checked).
//!
//! # Examples
//! ```
//! use std::sync::Arc;
//! use eirl_graph::Decoder;
//! use eirl_irl::channel::decoder::{DecoderChannel, DecoderPool, split_window_id};
//! use eirl_irl::{CommandChannel, VoteMode};
//! use rand::SeedableRng;
//! let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/decoder");
//! let decoder = Arc::new(Decoder::load(root.join("pruned.safetensors")).unwrap());
//! // One recording of 1024 samples per class (a smooth synthetic signal).
//! let recordings: Vec<Vec<f32>> = (0..decoder.classes())
//!     .map(|c| (0..1024).map(|i| ((i * (c + 1)) as f32 * 0.05).sin() * 50.0).collect())
//!     .collect();
//! let labels: Vec<usize> = (0..decoder.classes()).collect();
//! let ids: Vec<u64> = (0..decoder.classes() as u64).collect();
//! let pool = DecoderPool::from_recordings(decoder, recordings, &labels, ids, 0, 64).unwrap();
//! let mut ch = DecoderChannel::new(Arc::new(pool), 3, VoteMode::Consecutive).unwrap();
//! let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
//! let cmd = ch.send(0, &mut rng).unwrap();
//! let (_recording, t) = split_window_id(cmd.window.unwrap());
//! assert_eq!(t % 64, 0);
//! assert_eq!(cmd.votes, 3);
//! let acc = ch.accuracy(None).unwrap();
//! assert!(acc.exact && (0.0..=1.0).contains(&acc.overall));
//! ```

use std::sync::Arc;

use crate::channel::{Command, CommandChannel};
use crate::error::{Error, Result};
use crate::voting::{VoteAccuracy, VoteMode, plurality_accuracy};
use eirl_graph::{Decoder, Workspace};
use eirl_gridworld::limits;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Bits of a recording window id that hold the start sample (see the module docs).
pub const WINDOW_START_BITS: u32 = 32;

/// The id of the window of recording `recording` that starts at sample `start`:
/// `recording · 2³² + start`.
pub fn window_id(recording: u64, start: usize) -> u64 {
    (recording << WINDOW_START_BITS) | (start as u64 & ((1 << WINDOW_START_BITS) - 1))
}

/// The (recording id, start sample) of a recording window id ([`window_id`]'s inverse).
pub fn split_window_id(window: u64) -> (u64, usize) {
    (window >> WINDOW_START_BITS, (window & ((1 << WINDOW_START_BITS) - 1)) as usize)
}

/// SplitMix64's finaliser: a well-mixed `u64` from any `u64`.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// One recording (or window) of a pool.
#[derive(Debug, Clone)]
struct Recording {
    id: u64,
    label: usize,
    /// Its first sample in [`DecoderPool::samples`].
    start: usize,
    len: usize,
    /// Its first window in the cache (offset index 0).
    base: usize,
}

/// Whether the pool holds windows or recordings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Windows,
    Recordings,
}

/// The immutable part of a decoder channel, shared by every run: the decoder and its pool of
/// labelled windows or recordings (see the [module docs](self)).
#[derive(Debug)]
pub struct DecoderPool {
    decoder: Arc<Decoder>,
    samples: Vec<f32>,
    recordings: Vec<Recording>,
    kind: Kind,
    hop: usize,
    /// Windows in the cache: every (recording, offset index) with `k = 1`.
    units: usize,
    /// For each action, the recordings whose label is a class mapped to it.
    by_action: [Vec<usize>; 4],
    seed: u64,
}

impl DecoderPool {
    /// A pool of windows: `windows` row-major `n × N` (`N = decoder.window()`), `labels` their
    /// true classes, `ids` the id each window records (default `0..n`), `seed` mixed into every
    /// pick. With these, a channel is exactly the pre-recordings `eirl.DecoderChannel`.
    ///
    /// # Errors
    /// [`Error::BadWindow`] for a length that is not a multiple of `N` or a non-finite sample;
    /// [`Error::BadChannel`] for label/id counts that differ from `n`, a label outside the
    /// decoder's classes, or an action with no window.
    pub fn from_windows(
        decoder: Arc<Decoder>,
        windows: Vec<f32>,
        labels: &[usize],
        ids: Option<Vec<u64>>,
        seed: u64,
    ) -> Result<Self> {
        let w = decoder.window();
        if !windows.len().is_multiple_of(w) {
            return Err(Error::BadWindow {
                what: "windows".into(),
                why: format!("{} samples are not a whole number of {w}-sample windows", windows.len()),
            });
        }
        let n = windows.len() / w;
        let ids = ids.unwrap_or_else(|| (0..n as u64).collect());
        let recordings = (0..n).map(|i| (i * w, w)).collect::<Vec<_>>();
        Self::build(decoder, windows, &recordings, labels, ids, seed, w, Kind::Windows)
    }

    /// A pool of whole recordings: `recordings[i]` the samples of recording `ids[i]`, of true
    /// class `labels[i]`; windows start every `hop` samples (issue 12's default: 64).
    ///
    /// # Errors
    /// [`Error::BadWindow`] for a recording shorter than one window or with a non-finite sample;
    /// [`Error::BadChannel`] for `hop == 0`, label/id counts that differ, a label outside the
    /// decoder's classes, an id or a length of 2³² or more, or an action with no recording.
    pub fn from_recordings(
        decoder: Arc<Decoder>,
        recordings: Vec<Vec<f32>>,
        labels: &[usize],
        ids: Vec<u64>,
        seed: u64,
        hop: usize,
    ) -> Result<Self> {
        if hop == 0 {
            return Err(Error::BadChannel { why: "hop 0 must be a positive number of samples".into() });
        }
        let total: usize = recordings.iter().map(Vec::len).sum();
        limits::check_size("EEG bytes in the pool", total as u128 * 4, limits::MAX_BUFFER_BYTES)?;
        let mut samples = Vec::with_capacity(total);
        let mut spans = Vec::with_capacity(recordings.len());
        for r in &recordings {
            spans.push((samples.len(), r.len()));
            samples.extend_from_slice(r);
        }
        drop(recordings);
        Self::build(decoder, samples, &spans, labels, ids, seed, hop, Kind::Recordings)
    }

    #[expect(clippy::too_many_arguments, reason = "private: the two public constructors' union")]
    fn build(
        decoder: Arc<Decoder>,
        samples: Vec<f32>,
        spans: &[(usize, usize)],
        labels: &[usize],
        ids: Vec<u64>,
        seed: u64,
        hop: usize,
        kind: Kind,
    ) -> Result<Self> {
        let bad = |why: String| Error::BadChannel { why };
        let (n, w, classes) = (spans.len(), decoder.window(), decoder.classes());
        let what = if kind == Kind::Windows { "window" } else { "recording" };
        if labels.len() != n {
            return Err(bad(format!("{} labels for {n} {what}s", labels.len())));
        }
        if ids.len() != n {
            return Err(bad(format!("{} ids for {n} {what}s", ids.len())));
        }
        if classes >= usize::from(u8::MAX) {
            return Err(bad(format!("a decoder of {classes} classes: at most 254 are supported")));
        }
        let mut recordings = Vec::with_capacity(n);
        let mut units = 0usize;
        for (i, (&(start, len), (&label, &id))) in spans.iter().zip(labels.iter().zip(&ids)).enumerate() {
            if label >= classes {
                return Err(bad(format!("label {label} of {what} {i} is outside 0..{classes}")));
            }
            if len < w {
                return Err(Error::BadWindow {
                    what: format!("recording {id}"),
                    why: format!("{len} samples are fewer than the decoder's window of {w}"),
                });
            }
            if let Some(j) = samples[start..start + len].iter().position(|x| !x.is_finite()) {
                return Err(Error::BadWindow {
                    what: format!("{what} {id}"),
                    why: format!("sample {j} is not finite ({})", samples[start + j]),
                });
            }
            if kind == Kind::Recordings && (id >> WINDOW_START_BITS != 0 || len >> WINDOW_START_BITS != 0) {
                return Err(bad(format!(
                    "recording id {id} or its length {len} is 2^32 or more: window ids could not hold both"
                )));
            }
            recordings.push(Recording { id, label, start, len, base: units });
            units += (len - w) / hop + 1;
        }
        // The run's cache of decoded windows: a class byte and the logits per window.
        limits::check_size(
            "bytes of the decoded-window cache",
            units as u128 * (classes as u128 * 4 + 1),
            limits::MAX_BUFFER_BYTES,
        )?;
        let mut by_action: [Vec<usize>; 4] = Default::default();
        for (i, r) in recordings.iter().enumerate() {
            if let Some(list) = decoder.action(r.label).and_then(|a| by_action.get_mut(a)) {
                list.push(i);
            }
        }
        if let Some(a) = by_action.iter().position(Vec::is_empty) {
            return Err(bad(format!("no {what} of a class mapped to action {a} in the pool")));
        }
        Ok(Self { decoder, samples, recordings, kind, hop, units, by_action, seed })
    }

    /// The decoder.
    pub fn decoder(&self) -> &Arc<Decoder> {
        &self.decoder
    }

    /// Recordings (or windows) in the pool.
    pub fn len(&self) -> usize {
        self.recordings.len()
    }

    /// Whether the pool is empty (never: construction needs one per action).
    pub fn is_empty(&self) -> bool {
        self.recordings.is_empty()
    }

    /// Whether the pool holds whole recordings (else windows).
    pub fn has_recordings(&self) -> bool {
        self.kind == Kind::Recordings
    }

    /// Samples between window starts (the window length for a window pool).
    pub fn hop(&self) -> usize {
        self.hop
    }

    /// The seed mixed into every pick.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Distinct windows the pool can decode (every recording's offsets with one vote).
    pub fn windows(&self) -> usize {
        self.units
    }

    /// Recordings (or windows) per action `0..4`.
    pub fn per_action(&self) -> [usize; 4] {
        [0, 1, 2, 3].map(|a| self.by_action[a].len())
    }

    /// Start offsets of recording `r` with `k` consecutive windows (0 when it is too short).
    fn offsets(&self, r: usize, k: usize) -> usize {
        let rec = &self.recordings[r];
        let need = self.decoder.window() + (k - 1) * self.hop;
        if rec.len < need { 0 } else { (rec.len - need) / self.hop + 1 }
    }

    /// The id recorded for offset index `j` of recording `r`.
    fn id_of(&self, r: usize, j: usize) -> u64 {
        let rec = &self.recordings[r];
        match self.kind {
            Kind::Windows => rec.id,
            Kind::Recordings => window_id(rec.id, j * self.hop),
        }
    }
}

/// The decoder channel of one run: the shared pool, the decoder's scratch buffers and every
/// window decoded so far (see the [module docs](self)).
#[derive(Debug)]
pub struct DecoderChannel {
    pool: Arc<DecoderPool>,
    votes: usize,
    mode: VoteMode,
    /// Per action: (recording, offsets) with at least one start offset for a command.
    eligible: [Vec<(usize, usize)>; 4],
    workspace: Workspace,
    /// Decoded class per cached window, `u8::MAX` while not decoded.
    class: Vec<u8>,
    /// Logits per cached window, row-major `units × classes`.
    logits: Vec<f32>,
    /// The cached window of the last one-window command.
    last: Option<usize>,
    // Scratch of one command (no allocation per command once warm).
    draws: Vec<u8>,
    logit_sum: Vec<f64>,
    classes: Vec<usize>,
    units: Vec<(usize, usize)>,
}

impl DecoderChannel {
    /// A fresh channel over `pool` deciding each command from `votes` windows drawn as `mode`
    /// says (a window pool has no consecutive windows: with `votes > 1` it needs
    /// [`VoteMode::Independent`]).
    ///
    /// # Errors
    /// [`Error::BadChannel`] for `votes == 0`, consecutive votes over a window pool, or an action
    /// none of whose recordings holds `votes` consecutive windows; a size error above
    /// [`limits::MAX_VOTES`].
    pub fn new(pool: Arc<DecoderPool>, votes: usize, mode: VoteMode) -> Result<Self> {
        if votes == 0 {
            return Err(Error::BadChannel { why: format!("votes {votes} must be at least 1") });
        }
        limits::check_size("votes per command", votes as u128, limits::MAX_VOTES)?;
        if votes > 1 && mode == VoteMode::Consecutive && pool.kind == Kind::Windows {
            return Err(Error::BadChannel {
                why: "a pool of windows has no consecutive windows: use vote mode \"independent\", or a pool of recordings".into(),
            });
        }
        let k = if mode == VoteMode::Consecutive { votes } else { 1 };
        let mut eligible: [Vec<(usize, usize)>; 4] = Default::default();
        for (a, list) in pool.by_action.iter().enumerate() {
            eligible[a] = list.iter().map(|&r| (r, pool.offsets(r, k))).filter(|&(_, o)| o > 0).collect();
            if eligible[a].is_empty() {
                return Err(Error::BadChannel {
                    why: format!(
                        "no recording of action {a} holds {votes} consecutive windows of {} samples {} apart",
                        pool.decoder.window(),
                        pool.hop
                    ),
                });
            }
        }
        let classes = pool.decoder.classes();
        let workspace = pool.decoder.workspace();
        Ok(Self {
            class: vec![u8::MAX; pool.units],
            logits: vec![0.0; pool.units * classes],
            pool,
            votes,
            mode,
            eligible,
            workspace,
            last: None,
            draws: Vec::with_capacity(votes),
            logit_sum: Vec::with_capacity(classes),
            classes: Vec::new(),
            units: Vec::with_capacity(votes),
        })
    }

    /// The pool.
    pub fn pool(&self) -> &Arc<DecoderPool> {
        &self.pool
    }

    /// Windows decoded per command.
    pub fn votes(&self) -> usize {
        self.votes
    }

    /// How a command's windows are drawn.
    pub fn mode(&self) -> VoteMode {
        self.mode
    }

    /// The decoded class of cached window `u` of recording `r` (decoded once, with its logits).
    fn decode(&mut self, r: usize, u: usize) -> Result<u8> {
        if self.class[u] != u8::MAX {
            return Ok(self.class[u]);
        }
        let p = &*self.pool;
        let (w, c) = (p.decoder.window(), p.decoder.classes());
        let rec = &p.recordings[r];
        let start = rec.start + (u - rec.base) * p.hop;
        let logits = &mut self.logits[u * c..(u + 1) * c];
        p.decoder.logits_with(&p.samples[start..start + w], &mut self.workspace, logits).map_err(|e| {
            Error::BadChannel {
                why: format!("the decoder failed on window {}: {e}", p.id_of(r, u - rec.base)),
            }
        })?;
        // The first largest logit, as `Decoder::predict`.
        let class = logits.iter().enumerate().fold(0, |b, (j, &x)| if x > logits[b] { j } else { b });
        // Fits: classes < 255 (checked when the pool was built).
        self.class[u] = class as u8;
        Ok(self.class[u])
    }

    /// The action of decoded class `class`.
    fn action_of(&self, class: u8) -> Result<u8> {
        self.pool
            .decoder
            .action(usize::from(class))
            .and_then(|a| u8::try_from(a).ok())
            .filter(|&a| a < 4)
            .ok_or_else(|| Error::BadChannel {
                why: format!("decoded class {class} maps to no action in 0..4"),
            })
    }

    /// The (recording, offset index) of one seeded pick among `eligible[a]`.
    fn pick(&self, a: usize, rng: &mut ChaCha8Rng) -> (usize, usize) {
        let list = &self.eligible[a];
        let z = mix(rng.random::<u64>() ^ self.pool.seed);
        let (r, offsets) = list[(z % list.len() as u64) as usize];
        let j = if offsets > 1 { (mix(z) % offsets as u64) as usize } else { 0 };
        (r, j)
    }

    /// Decodes the windows of one command, `units` as (recording, offset index), and returns
    /// the plurality class and the index of its first window (the channel's one rule).
    fn decide(&mut self, units: &[(usize, usize)]) -> Result<(u8, usize)> {
        self.draws.clear();
        self.logit_sum.clear();
        let c = self.pool.decoder.classes();
        self.logit_sum.resize(c, 0.0);
        for &(r, j) in units {
            let u = self.pool.recordings[r].base + j;
            let class = self.decode(r, u)?;
            self.draws.push(class);
            for (s, &x) in self.logit_sum.iter_mut().zip(&self.logits[u * c..(u + 1) * c]) {
                *s += f64::from(x);
            }
        }
        self.classes.clear();
        self.classes.extend(self.draws.iter().map(|&d| usize::from(d)));
        let first = eirl_graph::plurality(&self.classes, &self.logit_sum)
            .and_then(|c| self.classes.iter().position(|&d| d == c))
            .ok_or_else(|| Error::BadChannel { why: "no vote was cast".into() })?;
        Ok((self.draws[first], first))
    }

    /// The channel's exact command accuracy with `votes` windows per command (default the
    /// channel's own), per intended action and overall (their mean).
    ///
    /// [`VoteMode::Consecutive`]: every (recording, offset) the channel can pick is decoded and
    /// voted by the channel's own rule, weighted by its pick probability (recording uniform
    /// among the action's, offset uniform among its own): exact, `lower == upper == per_action`.
    /// [`VoteMode::Independent`]: from the pooled confusion (the decoded-class distribution of
    /// one pick per action, every window decoded) by [`plurality_accuracy`] with ties split
    /// evenly; the channel breaks ties by summed logits, so its exact accuracy lies in
    /// `[lower, upper]` (see [`VoteAccuracy`]).
    ///
    /// # Errors
    /// As [`DecoderChannel::new`] for the votes; the decoder's errors.
    pub fn accuracy(&mut self, votes: Option<usize>) -> Result<VoteAccuracy> {
        let votes = votes.unwrap_or(self.votes);
        if votes != self.votes {
            // The eligible offsets depend on the votes: a channel with those votes, lent this
            // channel's cache of decoded windows (and handing it back, grown).
            let mut other = Self::new(Arc::clone(&self.pool), votes, self.mode)?;
            std::mem::swap(&mut other.class, &mut self.class);
            std::mem::swap(&mut other.logits, &mut self.logits);
            let acc = other.accuracy(None);
            std::mem::swap(&mut other.class, &mut self.class);
            std::mem::swap(&mut other.logits, &mut self.logits);
            return acc;
        }
        let c = self.pool.decoder.classes();
        match self.mode {
            VoteMode::Consecutive => {
                let mut per = [0.0; 4];
                let mut units = Vec::with_capacity(votes);
                for (a, acc) in per.iter_mut().enumerate() {
                    let list = self.eligible[a].clone();
                    for &(r, offsets) in &list {
                        let mut right = 0usize;
                        for j in 0..offsets {
                            units.clear();
                            units.extend((0..votes).map(|v| (r, j + v)));
                            let (class, _) = self.decide(&units)?;
                            right += usize::from(self.action_of(class).ok() == Some(a as u8));
                        }
                        *acc += right as f64 / offsets as f64;
                    }
                    *acc /= list.len() as f64;
                }
                let overall = per.iter().sum::<f64>() / 4.0;
                Ok(VoteAccuracy {
                    votes,
                    mode: VoteMode::Consecutive,
                    per_action: per,
                    lower: per,
                    upper: per,
                    overall,
                    exact: true,
                })
            }
            VoteMode::Independent => {
                let rows = self.pooled_confusion()?;
                let cta: Vec<u8> = (0..c)
                    .map(|j| {
                        self.pool.decoder.action(j).and_then(|a| u8::try_from(a).ok()).unwrap_or(u8::MAX)
                    })
                    .collect();
                // One window: no ties at all, exact.
                let mut acc = plurality_accuracy(&rows, c, &cta, votes, votes == 1)?;
                acc.mode = VoteMode::Independent;
                Ok(acc)
            }
        }
    }

    /// The pooled confusion of one pick: row-major `4 × classes`, row `a` the probability that
    /// one window picked for intended action `a` decodes as each class (every window decoded).
    ///
    /// # Errors
    /// The decoder's errors.
    pub fn pooled_confusion(&mut self) -> Result<Vec<f64>> {
        let c = self.pool.decoder.classes();
        let mut rows = vec![0.0f64; 4 * c];
        for a in 0..4 {
            let list: Vec<usize> = self.pool.by_action[a].clone();
            for &r in &list {
                let offsets = self.pool.offsets(r, 1);
                let base = self.pool.recordings[r].base;
                for j in 0..offsets {
                    let class = self.decode(r, base + j)?;
                    rows[a * c + usize::from(class)] += 1.0 / (offsets as f64 * list.len() as f64);
                }
            }
        }
        Ok(rows)
    }
}

impl CommandChannel for DecoderChannel {
    fn send(&mut self, intended: u8, rng: &mut ChaCha8Rng) -> Result<Command> {
        let a = usize::from(intended);
        if a >= 4 {
            return Err(Error::BadChannel { why: format!("intended action {intended} is not in 0..4") });
        }
        let mut units = std::mem::take(&mut self.units);
        units.clear();
        match self.mode {
            VoteMode::Consecutive => {
                let (r, j) = self.pick(a, rng);
                units.extend((0..self.votes).map(|v| (r, j + v)));
            }
            VoteMode::Independent => {
                for _ in 0..self.votes {
                    let p = self.pick(a, rng);
                    units.push(p);
                }
            }
        }
        let decided = self.decide(&units);
        let (r0, j0) = units[0];
        self.units = units;
        let (class, _) = decided?;
        self.last = (self.votes == 1).then(|| self.pool.recordings[r0].base + j0);
        let executed = self.action_of(class)?;
        Ok(Command {
            executed,
            window: Some(self.pool.id_of(r0, j0)),
            decoded: Some(class),
            votes: u32::try_from(self.votes).unwrap_or(u32::MAX),
        })
    }

    fn name(&self) -> &str {
        "decoder"
    }

    fn last_logits(&self) -> Option<&[f32]> {
        let c = self.pool.decoder.classes();
        self.last.map(|u| &self.logits[u * c..(u + 1) * c])
    }
}
