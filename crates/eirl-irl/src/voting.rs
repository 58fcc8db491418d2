//! Majority-vote commands (docs/method.md §8, issue 5): each command is decided from several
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
        // The rule of every voted command has one home, `eirl_graph::plurality` (the online
        // decoder casts its commands by it); ties by the summed logits only when every window
        // had them, else by the earliest-decoded class.
        let classes: Vec<usize> = self.draws.iter().map(|d| usize::from(d.0)).collect();
        let logits = if have_logits { &self.logit_sum[..] } else { &[] };
        let winner = eirl_graph::plurality(&classes, logits)
            .and_then(|c| self.draws.iter().find(|d| usize::from(d.0) == c).copied());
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

/// How the windows of one voted command are drawn (issue 12).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
pub enum VoteMode {
    /// `k` consecutive windows of one recording, `hop` samples apart, as an online system decodes
    /// them (the default).
    #[default]
    Consecutive,
    /// `k` windows drawn independently, each with its own recording and offset.
    Independent,
}

impl VoteMode {
    /// `"consecutive"` or `"independent"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Consecutive => "consecutive",
            Self::Independent => "independent",
        }
    }
}

impl std::str::FromStr for VoteMode {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        match s {
            "consecutive" => Ok(Self::Consecutive),
            "independent" => Ok(Self::Independent),
            other => Err(Error::BadChannel {
                why: format!("unknown vote mode {other:?}: use \"consecutive\" or \"independent\""),
            }),
        }
    }
}

/// The command accuracy of a voting channel: the probability that the executed action is the
/// intended one, per intended action `0..4` and averaged over the four.
///
/// `per_action` is the channel's exact accuracy when `exact` holds. For windows drawn independently
/// it is computed from the pooled confusion (each window's decoded class drawn from its intended
/// action's row) by the multinomial plurality rule with ties split evenly among the tied classes,
/// which is exact for a channel without logits (ties to the earliest-decoded class, each tied class
/// equally likely to come first); a decoder channel breaks ties by summed logits instead, so its
/// accuracy lies in `[lower, upper]`: `lower` counts only wins of a class of the intended action
/// with no other action's class tied, `upper` also every tie that involves one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VoteAccuracy {
    /// Windows decoded per command.
    pub votes: usize,
    /// How they were drawn.
    pub mode: VoteMode,
    /// Accuracy per intended action (see the type's docs for the tie rule).
    pub per_action: [f64; 4],
    /// A lower bound per action (ties all lost).
    pub lower: [f64; 4],
    /// An upper bound per action (ties all won).
    pub upper: [f64; 4],
    /// The mean of `per_action` over the four actions.
    pub overall: f64,
    /// Whether `per_action` is the channel's exact accuracy (always for consecutive windows; for
    /// independent ones when no tie can change the executed action, or the channel has no logits).
    pub exact: bool,
}

/// The most count vectors [`plurality_accuracy`] enumerates for one action: 2^24.
pub const MAX_ACCURACY_TERMS: usize = 1 << 24;

/// The accuracy of a `votes`-window plurality command whose windows are decoded independently:
/// `rows` is row-major `4 × classes`, row `a` the distribution of the decoded class of one window
/// of intended action `a`; class `c` executes action `class_to_action[c]` (a value ≥ 4: no action,
/// never correct). Enumerates the multisets of `votes` classes with their multinomial
/// probabilities; ties as [`VoteAccuracy`] states (`exact` is set when no tie mixes a class of the
/// intended action with another's, or `earliest_ties` says the channel breaks ties by the
/// earliest-decoded class).
///
/// # Errors
/// [`Error::BadChannel`] for a shape mismatch, a row that is not a distribution or `votes == 0`;
/// a size error when one row needs more than [`MAX_ACCURACY_TERMS`] count vectors.
///
/// # Examples
/// ```
/// use eirl_irl::plurality_accuracy;
/// // Each window right with probability 0.8, else one of the other three classes.
/// let mut rows = vec![0.0; 16];
/// for a in 0..4 { for c in 0..4 { rows[a * 4 + c] = if a == c { 0.8 } else { 0.2 / 3.0 }; } }
/// let three = plurality_accuracy(&rows, 4, &[0, 1, 2, 3], 3, true).unwrap();
/// assert!(three.overall > 0.8 && three.exact);
/// ```
pub fn plurality_accuracy(
    rows: &[f64],
    classes: usize,
    class_to_action: &[u8],
    votes: usize,
    earliest_ties: bool,
) -> Result<VoteAccuracy> {
    let bad = |why: String| Error::BadChannel { why };
    if votes == 0 {
        return Err(bad("votes 0 must be at least 1".into()));
    }
    limits::check_size("votes per command", votes as u128, limits::MAX_VOTES)?;
    if classes == 0 || rows.len() != 4 * classes || class_to_action.len() != classes {
        return Err(bad(format!(
            "{} row entries and {} class actions for 4 actions x {classes} classes",
            rows.len(),
            class_to_action.len()
        )));
    }
    let mut ln_fact = vec![0.0f64; votes + 1];
    for i in 1..=votes {
        ln_fact[i] = ln_fact[i - 1] + (i as f64).ln();
    }
    let (mut per, mut lower, mut upper) = ([0.0; 4], [0.0; 4], [0.0; 4]);
    let mut exact = true;
    for a in 0..4 {
        let row = &rows[a * classes..(a + 1) * classes];
        let sum: f64 = row.iter().sum();
        if row.iter().any(|p| !p.is_finite() || *p < 0.0) || (sum - 1.0).abs() > 1e-6 {
            return Err(bad(format!("row {a} of the decoded-class distribution sums to {sum}")));
        }
        // Classes that can be decoded at all; the others always count 0.
        let support: Vec<usize> = (0..classes).filter(|&c| row[c] > 0.0).collect();
        let terms = binomial(votes + support.len() - 1, support.len() - 1);
        limits::check_size("vote count vectors of the exact accuracy", terms, MAX_ACCURACY_TERMS)?;
        let ln_p: Vec<f64> = support.iter().map(|&c| (row[c] / sum).ln()).collect();
        let hit: Vec<bool> = support.iter().map(|&c| usize::from(class_to_action[c]) == a).collect();
        let mut counts = vec![0usize; support.len()];
        let mut acc = Acc::default();
        enumerate(&mut counts, 0, votes, &mut |n: &[usize]| {
            let ln =
                ln_fact[votes] + n.iter().zip(&ln_p).map(|(&k, &lp)| k as f64 * lp - ln_fact[k]).sum::<f64>();
            let p = ln.exp();
            let best = n.iter().copied().max().unwrap_or(0);
            let (mut tied, mut hits) = (0usize, 0usize);
            for (i, &k) in n.iter().enumerate() {
                if k == best {
                    tied += 1;
                    hits += usize::from(hit[i]);
                }
            }
            acc.per += p * hits as f64 / tied as f64;
            if hits == tied {
                acc.lower += p;
            }
            if hits > 0 {
                acc.upper += p;
            }
            if hits > 0 && hits < tied && p > 0.0 {
                acc.mixed = true;
            }
        });
        per[a] = acc.per;
        lower[a] = acc.lower;
        upper[a] = acc.upper;
        exact &= earliest_ties || !acc.mixed;
    }
    let overall = per.iter().sum::<f64>() / 4.0;
    Ok(VoteAccuracy { votes, mode: VoteMode::Independent, per_action: per, lower, upper, overall, exact })
}

#[derive(Default)]
struct Acc {
    per: f64,
    lower: f64,
    upper: f64,
    mixed: bool,
}

/// `C(n, k)` as a `u128`, saturating.
fn binomial(n: usize, k: usize) -> u128 {
    let k = k.min(n - k);
    let mut r: u128 = 1;
    for i in 0..k {
        r = r.saturating_mul((n - i) as u128) / (i as u128 + 1);
    }
    r
}

/// Calls `f` with every vector of non-negative counts summing to `left` over `counts[i..]`.
fn enumerate(counts: &mut [usize], i: usize, left: usize, f: &mut impl FnMut(&[usize])) {
    if i + 1 == counts.len() {
        counts[i] = left;
        f(counts);
        return;
    }
    for k in 0..=left {
        counts[i] = k;
        enumerate(counts, i + 1, left - k, f);
    }
}
