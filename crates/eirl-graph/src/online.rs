//! The online decoder: EEG samples in, one decision every `hop` samples out (issue 12).
//!
//! [`OnlineDecoder`] keeps the last N samples (N = the model's window) in a ring buffer fed by
//! [`OnlineDecoder::push`] in chunks of any size. Once N samples have arrived it decodes the
//! window ending at stream index N (one past its last sample), then every `hop` samples: the
//! decision of index k covers samples `end − N .. end` with `end = N + k·hop`, exactly the window
//! [`Decoder::predict_batch`] classifies when given those samples, so replaying a recording in any
//! chunking gives the decisions of the offline decoder.
//!
//! **Commands.** Decisions are grouped into consecutive runs of `votes` windows (decisions
//! `0..votes`, `votes..2·votes`, …); the last decision of each run carries the run's
//! [`plurality`] class as its `command`, the others `None`. With `votes = 1` every decision is a
//! command. The class → grid action map stays with the caller ([`Decoder::action`]): this crate
//! knows samples and classes, nothing of grids.
//!
//! **No allocation per decision.** The ring, the contiguous window, the forward-pass
//! [`Workspace`] (FFT scratch included), the logits and the vote tallies are allocated once in
//! [`OnlineDecoder::new`]; [`OnlineDecoder::push_with`] hands each decision to a callback as a
//! borrowed [`DecisionRef`]. The test `tests/online_alloc.rs` counts allocations with a counting
//! global allocator to hold this. [`OnlineDecoder::push`] is the convenience that collects owned
//! [`Decision`]s (one `Vec` per decision for the logits).
//!
//! ```no_run
//! use std::sync::Arc;
//! let decoder = Arc::new(eirl_graph::Decoder::load("models/abcd-p0.6/decoder.safetensors")?);
//! let mut online = eirl_graph::OnlineDecoder::new(Arc::clone(&decoder), 64, 1)?;
//! let samples = vec![0.0f32; 1000];
//! for d in online.push(&samples)? {
//!     println!("end {} class {} command {:?} in {:?}", d.end, d.window_class, d.command, d.decode);
//! }
//! # Ok::<(), eirl_graph::Error>(())
//! ```

use std::cmp::Ordering;
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::decoder::{Decoder, Workspace, argmax};
use crate::error::{Error, Result};

/// The most windows one command may vote over.
pub const MAX_VOTES: usize = 1 << 16;

/// One decision, borrowed from the decoder's buffers (see [`OnlineDecoder::push_with`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DecisionRef<'a> {
    /// The stream index one past the window's last sample (`N`, then `N + hop`, …).
    pub end: u64,
    /// The index of this decision (0, 1, …).
    pub index: u64,
    /// The decoded class of the window ending at `end`.
    pub window_class: usize,
    /// The window's logits (length C).
    pub logits: &'a [f32],
    /// The plurality class of the run of `votes` windows this decision completes, else `None`.
    pub command: Option<usize>,
    /// Time spent decoding and deciding (window copy, forward pass, vote).
    pub decode: Duration,
}

impl DecisionRef<'_> {
    /// An owned copy (allocates the logits).
    pub fn to_owned(&self) -> Decision {
        Decision {
            end: self.end,
            index: self.index,
            window_class: self.window_class,
            logits: self.logits.to_vec(),
            command: self.command,
            decode: self.decode,
        }
    }
}

/// One decision, owned (see [`DecisionRef`] for the fields).
#[derive(Debug, Clone, PartialEq)]
pub struct Decision {
    /// The stream index one past the window's last sample.
    pub end: u64,
    /// The index of this decision.
    pub index: u64,
    /// The decoded class of the window.
    pub window_class: usize,
    /// The window's logits (length C).
    pub logits: Vec<f32>,
    /// The command this decision completes, if any.
    pub command: Option<usize>,
    /// Time spent decoding and deciding.
    pub decode: Duration,
}

/// The plurality class of a run of window classes: the most frequent; ties broken by the largest
/// logit summed over the run (`logit_sum[class]`), then by the earliest-decoded of the tied
/// classes (an empty `logit_sum`: the earliest-decoded). `None` for an empty run. The one home of
/// the rule: `eirl_irl::Voting` decides its voted commands by it too.
///
/// ```
/// // 2 and 1 tie on two votes each; class 1 has the larger summed logit.
/// assert_eq!(eirl_graph::plurality(&[2, 1, 2, 1], &[0.0, 3.0, 1.0]), Some(1));
/// assert_eq!(eirl_graph::plurality(&[2, 1, 2], &[0.0, 3.0, 1.0]), Some(2));
/// ```
pub fn plurality(classes: &[usize], logit_sum: &[f64]) -> Option<usize> {
    let mut best: Option<(usize, usize)> = None; // (class, count)
    let logit = |c: usize| logit_sum.get(c).copied().unwrap_or(f64::NEG_INFINITY);
    for (i, &c) in classes.iter().enumerate() {
        if classes[..i].contains(&c) {
            continue; // counted at its first appearance
        }
        let count = classes[i..].iter().filter(|&&x| x == c).count();
        best = match best {
            // A later class takes a tie only with a strictly larger summed logit (not a NaN).
            Some((b, n))
                if n > count
                    || (n == count && logit(c).partial_cmp(&logit(b)) != Some(Ordering::Greater)) =>
            {
                Some((b, n))
            }
            _ => Some((c, count)),
        };
    }
    best.map(|(c, _)| c)
}

/// The online decoder (see the [module documentation](self)).
#[derive(Debug)]
pub struct OnlineDecoder {
    decoder: Arc<Decoder>,
    hop: usize,
    votes: usize,
    /// The last N samples, oldest at `head` once full.
    ring: Vec<f32>,
    head: usize,
    /// Samples pushed so far.
    seen: u64,
    /// The stream index of the next decision's `end`.
    next_end: u64,
    decisions: u64,
    window: Vec<f32>,
    ws: Workspace,
    logits: Vec<f32>,
    /// Classes of the current run of votes, and their logits summed per class.
    run: Vec<usize>,
    logit_sum: Vec<f64>,
}

impl OnlineDecoder {
    /// An online decoder of `decoder` deciding every `hop` samples, a command every `votes`
    /// decisions.
    ///
    /// # Errors
    /// [`Error::Setting`] when `hop` is 0 or above the window length, or `votes` is 0 or above
    /// [`MAX_VOTES`].
    pub fn new(decoder: Arc<Decoder>, hop: usize, votes: usize) -> Result<Self> {
        let n = decoder.window();
        if hop == 0 || hop > n {
            return Err(Error::Setting {
                what: "hop",
                why: format!("{hop} must be in 1..={n} (the window length), so that no sample is skipped"),
            });
        }
        if votes == 0 || votes > MAX_VOTES {
            return Err(Error::Setting { what: "votes", why: format!("{votes} must be in 1..={MAX_VOTES}") });
        }
        let c = decoder.classes();
        Ok(OnlineDecoder {
            hop,
            votes,
            ring: vec![0.0; n],
            head: 0,
            seen: 0,
            next_end: n as u64,
            decisions: 0,
            window: vec![0.0; n],
            ws: decoder.workspace(),
            logits: vec![0.0; c],
            run: Vec::with_capacity(votes),
            logit_sum: vec![0.0; c],
            decoder,
        })
    }

    /// The decoder.
    pub fn decoder(&self) -> &Arc<Decoder> {
        &self.decoder
    }

    /// Samples between decisions.
    pub fn hop(&self) -> usize {
        self.hop
    }

    /// Windows per command.
    pub fn votes(&self) -> usize {
        self.votes
    }

    /// The window length N.
    pub fn window(&self) -> usize {
        self.ring.len()
    }

    /// Samples pushed so far (the stream index of the next sample).
    pub fn samples_seen(&self) -> u64 {
        self.seen
    }

    /// Decisions made so far.
    pub fn decisions(&self) -> u64 {
        self.decisions
    }

    /// The `end` of the next decision.
    pub fn next_end(&self) -> u64 {
        self.next_end
    }

    /// Forgets every sample and vote: the next decision ends at stream index N again.
    pub fn reset(&mut self) {
        self.head = 0;
        self.seen = 0;
        self.next_end = self.ring.len() as u64;
        self.decisions = 0;
        self.run.clear();
        self.logit_sum.iter_mut().for_each(|v| *v = 0.0);
    }

    /// Feeds `samples` (any length) and calls `on_decision` for every decision they complete, in
    /// order; returns how many there were. Allocates nothing.
    ///
    /// The chunk is checked whole before any of it is used: on an error the decoder's state is
    /// unchanged.
    ///
    /// # Errors
    /// [`Error::NonFiniteSample`] naming the stream index of the first NaN or infinite sample.
    pub fn push_with(
        &mut self,
        samples: &[f32],
        mut on_decision: impl FnMut(DecisionRef<'_>),
    ) -> Result<usize> {
        if let Some(i) = samples.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFiniteSample { index: self.seen + i as u64, value: samples[i] });
        }
        let n = self.ring.len();
        let mut rest = samples;
        let mut made = 0;
        while !rest.is_empty() {
            // Copy up to the next decision boundary (or the end of the chunk).
            let need = usize::try_from(self.next_end - self.seen).unwrap_or(usize::MAX);
            let take = need.min(rest.len());
            let (now, later) = rest.split_at(take);
            rest = later;
            self.write(now);
            if self.seen == self.next_end {
                let start = Instant::now();
                let (old, new) = self.ring.split_at(self.head);
                self.window[..n - self.head].copy_from_slice(new);
                self.window[n - self.head..].copy_from_slice(old);
                self.decoder.forward_checked(&self.window, &mut self.ws, &mut self.logits);
                let class = argmax(&self.logits);
                self.run.push(class);
                for (s, &l) in self.logit_sum.iter_mut().zip(&self.logits) {
                    *s += f64::from(l);
                }
                let command = if self.run.len() == self.votes {
                    let c = plurality(&self.run, &self.logit_sum);
                    self.run.clear();
                    self.logit_sum.iter_mut().for_each(|v| *v = 0.0);
                    c
                } else {
                    None
                };
                let decode = start.elapsed();
                on_decision(DecisionRef {
                    end: self.next_end,
                    index: self.decisions,
                    window_class: class,
                    logits: &self.logits,
                    command,
                    decode,
                });
                self.decisions += 1;
                self.next_end += self.hop as u64;
                made += 1;
            }
        }
        Ok(made)
    }

    /// Feeds `samples` and returns the decisions they complete, owned.
    ///
    /// # Errors
    /// As [`OnlineDecoder::push_with`].
    pub fn push(&mut self, samples: &[f32]) -> Result<Vec<Decision>> {
        let mut out = Vec::new();
        self.push_with(samples, |d| out.push(d.to_owned()))?;
        Ok(out)
    }

    /// Appends samples to the ring (only the last N matter).
    fn write(&mut self, samples: &[f32]) {
        let n = self.ring.len();
        self.seen += samples.len() as u64;
        let tail = &samples[samples.len().saturating_sub(n)..];
        let first = tail.len().min(n - self.head);
        self.ring[self.head..self.head + first].copy_from_slice(&tail[..first]);
        self.ring[..tail.len() - first].copy_from_slice(&tail[first..]);
        self.head = (self.head + tail.len()) % n;
    }
}
