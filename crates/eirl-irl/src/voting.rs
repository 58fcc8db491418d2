//! Majority-vote commands (method.md §8, issue 5): each command is decided from several
//! independently drawn decoded windows of the intended class, as BCIs accumulate evidence over
//! repetitions.
//!
//! [`Voting`] wraps any [`CommandChannel`]: it sends the intended action `votes` times through the
//! inner channel and executes the action of the plurality class. Ties are broken by the class with
//! the largest logit summed over all `votes` windows when the inner channel has a real decoder
//! ([`CommandChannel::last_logits`]), else by the earliest-decoded of the tied classes. With
//! `votes == 1` it is exactly the inner channel (same draws, same command).

use crate::channel::{Command, CommandChannel};
use crate::error::{Error, Result};
use eirl_gridworld::limits;
use rand_chacha::ChaCha8Rng;

/// A channel deciding each command by plurality over `votes` windows of the inner channel.
///
/// The step records the first window's id, the winning class as `decoded` and the count as
/// `votes`. A channel without decoded classes (the perfect one) votes on executed actions.
///
/// # Examples
/// ```
/// use eirl_irl::{CommandChannel, ConfusionChannel, Voting};
/// use rand::SeedableRng;
/// let m = vec![0.7, 0.1, 0.1, 0.1,  0.1, 0.7, 0.1, 0.1,  0.1, 0.1, 0.7, 0.1,  0.1, 0.1, 0.1, 0.7];
/// let mut ch = Voting::new(ConfusionChannel::new(m, 4, None).unwrap(), 5).unwrap();
/// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
/// let cmd = ch.send(2, &mut rng).unwrap();
/// assert_eq!(cmd.votes, 5);
/// assert!(cmd.executed < 4);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Voting<C> {
    inner: C,
    votes: usize,
    /// Per vote: (class, executed action) of the current command.
    draws: Vec<(u8, u8)>,
    /// Logits summed over the current command's windows (empty when some window had none).
    logit_sum: Vec<f64>,
}

impl<C: CommandChannel> Voting<C> {
    /// Wraps `inner`, deciding each command from `votes` windows (1 = the inner channel as is).
    ///
    /// # Errors
    /// [`Error::BadChannel`] when `votes` is 0; a size error (wrapped) above
    /// [`limits::MAX_VOTES`].
    pub fn new(inner: C, votes: usize) -> Result<Self> {
        if votes == 0 {
            return Err(Error::BadChannel { why: format!("votes {votes} must be at least 1") });
        }
        limits::check_size("votes per command", votes as u128, limits::MAX_VOTES)?;
        Ok(Self { inner, votes, draws: Vec::with_capacity(votes), logit_sum: Vec::new() })
    }

    /// Windows decoded per command.
    pub fn votes(&self) -> usize {
        self.votes
    }

    /// The wrapped channel.
    pub fn inner(&self) -> &C {
        &self.inner
    }
}

impl<C: CommandChannel> CommandChannel for Voting<C> {
    fn send(&mut self, intended: u8, rng: &mut ChaCha8Rng) -> Result<Command> {
        if self.votes == 1 {
            return self.inner.send(intended, rng);
        }
        self.draws.clear();
        self.logit_sum.clear();
        let mut have_logits = true;
        let mut first_window = None;
        let mut any_decoded = false;
        for v in 0..self.votes {
            let cmd = self.inner.send(intended, rng)?;
            if v == 0 {
                first_window = cmd.window;
            }
            any_decoded |= cmd.decoded.is_some();
            self.draws.push((cmd.decoded.unwrap_or(cmd.executed), cmd.executed));
            match (have_logits, self.inner.last_logits()) {
                (true, Some(l)) if v == 0 => self.logit_sum.extend(l.iter().map(|&x| f64::from(x))),
                (true, Some(l)) if l.len() == self.logit_sum.len() => {
                    self.logit_sum.iter_mut().zip(l).for_each(|(s, &x)| *s += f64::from(x));
                }
                _ => have_logits = false,
            }
        }
        // Tally in order of first appearance: (class, action, count).
        let mut tally: Vec<(u8, u8, usize)> = Vec::new();
        for &(class, action) in &self.draws {
            match tally.iter_mut().find(|t| t.0 == class) {
                Some(t) => t.2 += 1,
                None => tally.push((class, action, 1)),
            }
        }
        let best = tally.iter().map(|t| t.2).max().unwrap_or(0);
        let logit = |c: u8| self.logit_sum.get(usize::from(c)).copied().unwrap_or(f64::NEG_INFINITY);
        let mut winner: Option<(u8, u8)> = None;
        for &(class, action, count) in &tally {
            if count != best {
                continue;
            }
            winner = match winner {
                // Earliest-decoded wins unless real logits say otherwise.
                Some(w) if !(have_logits && logit(class) > logit(w.0)) => Some(w),
                _ => Some((class, action)),
            };
        }
        let (class, executed) = winner.ok_or_else(|| Error::BadChannel { why: "no vote was cast".into() })?;
        Ok(Command {
            executed,
            window: first_window,
            decoded: any_decoded.then_some(class),
            votes: u32::try_from(self.votes).unwrap_or(u32::MAX),
        })
    }

    fn name(&self) -> &str {
        self.inner.name()
    }
}
