//! Command channels (docs/method.md §8): how an operator's intended action becomes the executed one.
//!
//! The trait is object-safe and knows nothing of EEG. With the cargo feature `decoder`,
//! [`decoder`] implements it with real EEG windows or recordings through the real decoder
//! (`eirl-graph`, which eirl-irl also uses for the plurality rule of [`Voting`](crate::Voting)).

#[cfg(feature = "decoder")]
pub mod decoder;

use crate::error::{Error, Result};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// What the channel did with one intended action.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Command {
    /// The action executed (`0..4`).
    pub executed: u8,
    /// The EEG window sent through the decoder, when there is one.
    pub window: Option<u64>,
    /// The class the decoder returned, when there is one (for a vote: the winning class).
    pub decoded: Option<u8>,
    /// How many windows were decoded for this command (1 without voting); with voting,
    /// `window` is the first of them.
    pub votes: u32,
}

/// Intended action → executed action (+ optional window id and decoded class).
pub trait CommandChannel {
    /// Sends `intended` (`0..4`) through the channel, drawing any randomness from `rng`.
    ///
    /// # Errors
    /// Implementation-defined (a decoder failing on a window, for example).
    fn send(&mut self, intended: u8, rng: &mut ChaCha8Rng) -> Result<Command>;

    /// A short name for metadata (`"perfect"`, `"confusion"`, `"decoder"`).
    fn name(&self) -> &str;

    /// The decoder's logits for the window of the last [`send`](Self::send), when the channel
    /// has a real decoder (used by [`Voting`](crate::Voting) to break ties); `None` by default.
    fn last_logits(&self) -> Option<&[f32]> {
        None
    }
}

/// Executes exactly the intended action.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PerfectChannel;

impl CommandChannel for PerfectChannel {
    fn send(&mut self, intended: u8, _rng: &mut ChaCha8Rng) -> Result<Command> {
        Ok(Command { executed: intended, window: None, decoded: None, votes: 1 })
    }

    fn name(&self) -> &str {
        "perfect"
    }
}

/// Samples the decoded class from a decoder's measured confusion matrix: the intended action's
/// class `c` (the first class mapped to it) is decoded as class `j` with probability `C[c, j]`,
/// and class `j` executes action `class_to_action[j]`.
///
/// # Examples
/// ```
/// use eirl_irl::{CommandChannel, ConfusionChannel};
/// use rand::SeedableRng;
/// let mut ch = ConfusionChannel::new(vec![0.9, 0.1, 0.0, 0.0,  0.0, 1.0, 0.0, 0.0,
///                                         0.0, 0.0, 1.0, 0.0,  0.0, 0.0, 0.0, 1.0], 4, None).unwrap();
/// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
/// assert_eq!(ch.send(2, &mut rng).unwrap().executed, 2);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct ConfusionChannel {
    classes: usize,
    cumulative: Vec<f64>,
    class_to_action: Vec<u8>,
    action_to_class: [usize; 4],
}

impl ConfusionChannel {
    /// A channel from a row-major `classes × classes` row-stochastic matrix and a class → action
    /// map (default for 4 classes: the identity, class `a` ↔ action `a`).
    ///
    /// # Errors
    /// [`Error::BadChannel`] for a wrong size, a negative or non-finite entry, a row not summing
    /// to 1 (within 1e-6), a missing map for other than 4 classes, an action outside `0..4`, or an
    /// action no class maps to.
    pub fn new(matrix: Vec<f64>, classes: usize, class_to_action: Option<Vec<u8>>) -> Result<Self> {
        let bad = |why: String| Error::BadChannel { why };
        if classes == 0 || matrix.len() != classes * classes {
            return Err(bad(format!("{} entries for a {classes}x{classes} confusion matrix", matrix.len())));
        }
        for (c, row) in matrix.chunks_exact(classes).enumerate() {
            let sum: f64 = row.iter().sum();
            if row.iter().any(|x| !x.is_finite() || *x < 0.0) || (sum - 1.0).abs() > 1e-6 {
                return Err(bad(format!(
                    "row {c} of the confusion matrix is not a distribution (sums to {sum})"
                )));
            }
        }
        let map = match class_to_action {
            Some(m) => m,
            None if classes == 4 => vec![0, 1, 2, 3],
            None => {
                return Err(bad(format!("a {classes}-class matrix needs a class → action map")));
            }
        };
        if map.len() != classes {
            return Err(bad(format!(
                "the class → action map has {} entries for {classes} classes",
                map.len()
            )));
        }
        if let Some(c) = map.iter().position(|&a| a >= 4) {
            return Err(bad(format!("class {c} maps to action {} outside 0..4", map[c])));
        }
        let mut action_to_class = [usize::MAX; 4];
        for (c, &a) in map.iter().enumerate().rev() {
            action_to_class[usize::from(a)] = c;
        }
        if let Some(a) = action_to_class.iter().position(|&c| c == usize::MAX) {
            return Err(bad(format!("no class maps to action {a}")));
        }
        let mut cumulative = Vec::with_capacity(matrix.len());
        for row in matrix.chunks_exact(classes) {
            let mut acc = 0.0;
            for &p in row {
                acc += p;
                cumulative.push(acc);
            }
        }
        Ok(Self { classes, cumulative, class_to_action: map, action_to_class })
    }

    /// The exact command accuracy of this channel wrapped in [`Voting`](crate::Voting) with
    /// `votes` windows: one window of intended action `a` is decoded as class `j` with probability
    /// `C[c, j]` (`c` the first class of `a`), and ties go to the earliest-decoded class, so
    /// [`plurality_accuracy`](crate::plurality_accuracy) is exact here.
    ///
    /// # Errors
    /// As [`plurality_accuracy`](crate::plurality_accuracy).
    pub fn accuracy(&self, votes: usize) -> Result<crate::VoteAccuracy> {
        let n = self.classes;
        let mut rows = Vec::with_capacity(4 * n);
        for &c in &self.action_to_class {
            let cum = &self.cumulative[c * n..(c + 1) * n];
            rows.extend((0..n).map(|j| cum[j] - if j == 0 { 0.0 } else { cum[j - 1] }));
        }
        crate::plurality_accuracy(&rows, n, &self.class_to_action, votes, true)
    }
}

impl CommandChannel for ConfusionChannel {
    fn send(&mut self, intended: u8, rng: &mut ChaCha8Rng) -> Result<Command> {
        let c = *self
            .action_to_class
            .get(usize::from(intended))
            .ok_or_else(|| Error::BadChannel { why: format!("intended action {intended} is not in 0..4") })?;
        let row = &self.cumulative[c * self.classes..(c + 1) * self.classes];
        let u: f64 = rng.random::<f64>() * row[self.classes - 1];
        let j = row.iter().position(|&x| u < x).unwrap_or(self.classes - 1);
        Ok(Command {
            executed: self.class_to_action[j],
            window: None,
            decoded: Some(u8::try_from(j).unwrap_or(u8::MAX)),
            votes: 1,
        })
    }

    fn name(&self) -> &str {
        "confusion"
    }
}

impl<C: CommandChannel + ?Sized> CommandChannel for Box<C> {
    fn send(&mut self, intended: u8, rng: &mut ChaCha8Rng) -> Result<Command> {
        (**self).send(intended, rng)
    }

    fn name(&self) -> &str {
        (**self).name()
    }

    fn last_logits(&self) -> Option<&[f32]> {
        (**self).last_logits()
    }
}
